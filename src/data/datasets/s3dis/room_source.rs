//! One S3DIS room as a cloud of the dataset: read through the binary cache, optionally one side
//! of a cut across the room, with the indoor features.

use std::path::PathBuf;

use super::room_cache::{read_s3dis_room_cached, source_fingerprint};
use super::room_cut::{RoomCut, cut_room};
use super::room_file::S3disRoom;
use crate::data::cloud_index::file_fingerprint;
use crate::data::cloud_source::CloudSource;
use crate::data::point_recipe::{PointRecipe, RawPoints};
use crate::data::segmentation_batch::SegmentationCloud;
use crate::data::segmentation_splits::absolute;
use crate::error::Result;

/// Features per point of an S3DIS room: `x - cx, y - cy, z - z_min, r, g, b`.
pub const S3DIS_FEATURES: usize = 6;
/// An S3DIS room folder (holding `Annotations/`), read through the binary cache.
#[derive(Clone, Debug, PartialEq)]
pub struct S3disRoomSource {
    /// The room folder.
    pub room: PathBuf,
    /// The cache folder.
    pub cache: PathBuf,
    /// Skip unreadable annotation lines.
    pub skip_bad_lines: bool,
    /// Only one side of the room cut across an axis: `(cut, the low (training) side)`.
    pub part: Option<(RoomCut, bool)>,
}

impl CloudSource for S3disRoomSource {
    fn read_points(&self) -> Result<SegmentationCloud> {
        let (parsed, _) = read_s3dis_room_cached(&self.room, &self.cache, self.skip_bad_lines)?;
        let parsed = match &self.part {
            Some((cut, low_side)) => cut_room(parsed, cut, *low_side),
            None => parsed,
        };
        Ok(s3dis_cloud(parsed))
    }

    fn file(&self, _name: &str) -> PathBuf {
        self.room.clone()
    }

    fn empty_reason(&self) -> &'static str {
        "holds no point (on this side of the cut)"
    }

    fn index_key(&self, _name: &str) -> String {
        let side = self.part.map_or("", |(_, low)| if low { "#train" } else { "#test" });
        format!("{}{side}", absolute(&self.room).display())
    }

    /// The fingerprint of the room's annotation files and of how they are read.
    fn fingerprint(&self) -> Result<u64> {
        let recipe = format!("s3dis {} {:?}", self.skip_bad_lines, self.part);
        Ok(source_fingerprint(&self.room)? ^ file_fingerprint(&[], &recipe)?)
    }
}

/// A room as the network sees it: features `x - cx, y - cy, z - z_min, r, g, b` with the
/// origin at the centre of the room's floor.
fn s3dis_cloud(room: S3disRoom) -> SegmentationCloud {
    let points = RawPoints { positions: room.positions, colours: Some(&room.colours), intensity: None };
    let (cloud, _) = PointRecipe::indoor().cloud(&room.name.replace('/', "_"), points, room.labels);
    debug_assert_eq!(cloud.feature_dim, S3DIS_FEATURES);
    cloud
}
