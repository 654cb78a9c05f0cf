//! One self-contained HTML page that shows point clouds in 3D (orbit, pan, zoom, point size),
//! coloured by predicted class, true class, right / wrong, or any other per-point field, with a
//! legend that counts and toggles each class, and for flow the first frame moved by its flow over
//! the second. Everything is inside the file: the data as base64 in a JSON block, the renderer
//! (`viewer.js`, our own, drawing into a 2D canvas) as a script.

use std::collections::BTreeMap;

use crate::error::Result;
use crate::io::{PointChunks, PointTable};
use crate::viz::PictureStyle;

/// Points drawn per cloud at most; a larger cloud is shown as an even subsample (the legend
/// keeps the full counts). Measured in headless Chromium 156 on this project's 2-core CPU, with
/// a test run beside it: one frame of 200,000 points took 115-212 ms over three loads, of
/// 300,000 points 197 ms; the page draws at most one frame per animation frame while orbiting.
pub const MAX_SHOWN_POINTS: usize = 200_000;

/// The class written for "no class" (an ignored or unpredicted point).
const NO_CLASS: u16 = u16::MAX;

/// One cloud of the page.
#[derive(Clone, Debug, Default)]
pub struct ViewerCloud {
    /// Shown in the legend and the cloud chooser.
    pub name: String,
    /// `[n, 3]`.
    pub positions: Vec<f32>,
    /// Predicted class per point (`[n]`), if any; classes not named count as no class.
    pub predicted: Option<Vec<u32>>,
    /// True class per point (`[n]`), if known.
    pub truth: Option<Vec<u32>>,
    /// Other per-point values to colour by (`[n]` each): intensity, flow length, ...
    pub fields: Vec<(String, Vec<f32>)>,
    /// The file's own colours, `[n, 3]` in 0..=255.
    pub rgb: Option<Vec<u8>>,
    /// Flow of every point (`[n, 3]`): the page draws the moved points over `second`.
    pub flow: Option<Vec<f32>>,
    /// The second frame of a flow pair, `[m, 3]`.
    pub second: Option<Vec<f32>>,
    /// The whole cloud's size and class counts when the arrays above hold a subsample of it;
    /// `None`: they hold the whole cloud, and the page counts them.
    pub whole: Option<WholeCloud>,
}

/// The size and class counts of a cloud shown as a subsample (a file read in chunks); classes
/// of 65,535 and above are not counted.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WholeCloud {
    /// Points in the whole cloud.
    pub points: usize,
    /// Points per predicted class.
    pub predicted: BTreeMap<u32, u64>,
    /// Points per true class.
    pub truth: BTreeMap<u32, u64>,
}

/// Fields that hold a predicted class, and a true one, in the order they are looked for.
const PREDICTED_FIELDS: [&str; 4] = ["class", "prediction", "pred", "classification"];
const TRUE_FIELDS: [&str; 4] = ["label", "truth", "gt", "semantic"];

impl ViewerCloud {
    /// A point file's points as the page shows them: its predicted class (a `class` field, as
    /// `pccn-predict` writes) and true class (`label`) where it has them, its colours, its flow
    /// (`fx fy fz`, with the flow length as a field) and every other field to colour by.
    ///
    /// # Errors
    /// A file without x/y/z, or a class field that is not a non-negative integer (naming the
    /// file and the row).
    pub fn from_table(name: &str, table: &PointTable) -> Result<Self> {
        let labels =
            |names: &[&str]| -> Result<Option<Vec<u32>>> { names.iter().find(|n| table.has(n)).map(|n| table.labels(n)).transpose() };
        let flow = match (table.column("fx"), table.column("fy"), table.column("fz")) {
            (Some(x), Some(y), Some(z)) => Some(x.iter().zip(y).zip(z).flat_map(|((a, b), c)| [*a, *b, *c]).collect::<Vec<f32>>()),
            _ => None,
        };
        let shown_otherwise = |field: &str| {
            ["x", "y", "z", "red", "green", "blue", "r", "g", "b", "fx", "fy", "fz"].contains(&field)
                || PREDICTED_FIELDS.contains(&field)
                || TRUE_FIELDS.contains(&field)
        };
        let mut fields: Vec<(String, Vec<f32>)> = table
            .names()
            .into_iter()
            .filter(|n| !shown_otherwise(n))
            .filter_map(|n| Some((n.to_string(), table.column(n)?.to_vec())))
            .collect();
        if let Some(flow) = &flow {
            fields.push(("flow length".into(), flow.chunks_exact(3).map(|f| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()).collect()));
        }
        Ok(ViewerCloud {
            name: name.to_string(),
            positions: table.positions()?,
            predicted: labels(&PREDICTED_FIELDS)?,
            truth: labels(&TRUE_FIELDS)?,
            fields,
            rgb: table.colours().map(|c| c.iter().map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8).collect()),
            flow,
            second: None,
            whole: None,
        })
    }

    /// [`ViewerCloud::from_table`] for a file read in chunks: only the rows the page draws are
    /// kept (an even subsample of at most [`MAX_SHOWN_POINTS`]), and the classes of every row
    /// are counted for the legend.
    ///
    /// # Errors
    /// As [`ViewerCloud::from_table`], the row of a bad class counted in the whole file; or the
    /// file cannot be read again.
    pub fn from_chunks(name: &str, chunks: &PointChunks) -> Result<Self> {
        let every = chunks.len().div_ceil(MAX_SHOWN_POINTS).max(1);
        let mut whole = WholeCloud { points: chunks.len(), ..WholeCloud::default() };
        let mut kept: Vec<(String, Vec<f32>)> = Vec::new();
        chunks.for_each_chunk(|first, chunk| {
            if kept.is_empty() {
                kept = chunk.names().into_iter().map(|n| (n.to_string(), Vec::new())).collect();
            }
            for (fields, counts) in [(&PREDICTED_FIELDS, &mut whole.predicted), (&TRUE_FIELDS, &mut whole.truth)] {
                if let Some(field) = fields.iter().find(|n| chunk.has(n)) {
                    // Classes the page cannot show (u16 codes) are not counted, so a hostile
                    // file cannot grow the counts beyond 65,535 entries.
                    for class in chunk.labels_from(field, first)?.into_iter().filter(|&c| c < u32::from(NO_CLASS)) {
                        *counts.entry(class).or_default() += 1;
                    }
                }
            }
            for (name, values) in &mut kept {
                let column = chunk.column(name).unwrap_or_default();
                values.extend((first.next_multiple_of(every) - first..column.len()).step_by(every).map(|r| column[r]));
            }
            Ok(())
        })?;
        let table = PointTable::from_columns(chunks.path().to_path_buf(), chunks.format(), chunks.origin(), kept)?;
        let mut cloud = Self::from_table(name, &table)?;
        cloud.whole = Some(whole);
        Ok(cloud)
    }

    /// The classes the cloud holds, predicted or true: those of the shown points, then those
    /// counted in the whole cloud (repeats included).
    pub fn classes(&self) -> impl Iterator<Item = u32> + '_ {
        let shown = self.predicted.iter().chain(self.truth.iter()).flatten().copied();
        shown.chain(self.whole.iter().flat_map(|w| w.predicted.keys().chain(w.truth.keys())).copied())
    }
}

/// A page of clouds sharing one class list.
#[derive(Clone, Debug, Default)]
pub struct ViewerPage {
    /// The page's title.
    pub title: String,
    /// Class names, in label order.
    pub class_names: Vec<String>,
    /// Each class's colour.
    pub colours: Vec<[u8; 3]>,
    /// The clouds, the first shown first.
    pub clouds: Vec<ViewerCloud>,
}

impl ViewerPage {
    /// A page of `clouds` whose classes `class_names` are coloured as `style` colours them.
    pub fn styled(title: String, class_names: Vec<String>, style: PictureStyle, clouds: Vec<ViewerCloud>) -> Self {
        let colours = (0..class_names.len() as u32).map(|c| style.colour(c)).collect();
        ViewerPage { title, class_names, colours, clouds }
    }

    /// The page as HTML.
    pub fn html(&self) -> String {
        let classes: Vec<serde_json::Value> = self
            .class_names
            .iter()
            .enumerate()
            .map(|(i, name)| serde_json::json!({ "name": name, "colour": self.colours.get(i).copied().unwrap_or([255, 255, 255]) }))
            .collect();
        let clouds: Vec<serde_json::Value> = self.clouds.iter().map(|c| self.cloud_json(c)).collect();
        let data = serde_json::json!({ "title": self.title, "classes": classes, "clouds": clouds });
        // `</` cannot occur in the JSON's strings unescaped inside a script element.
        let data = data.to_string().replace("</", "<\\/");
        let title = escape(&self.title);
        format!(
            "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{title}</title>\n<style>{STYLE}</style></head>\n<body><canvas id=\"view\"></canvas><div id=\"side\"><h1>{title}</h1><select id=\"cloud\"></select><label>colour by <select id=\"colour\"></select></label><label>point size <input id=\"size\" type=\"range\" min=\"1\" max=\"8\" value=\"2\"></label><div id=\"legend\"></div><p class=\"help\">drag: orbit, shift-drag: pan, wheel: zoom</p></div>\n<script id=\"pccn-data\" type=\"application/json\">{data}</script>\n<script>{}</script>\n</body></html>\n",
            include_str!("viewer.js")
        )
    }

    fn cloud_json(&self, cloud: &ViewerCloud) -> serde_json::Value {
        let n = cloud.positions.len() / 3;
        let shown = shown_rows(n);
        let pick = |values: &[f32], width: usize| -> Vec<f32> {
            shown.iter().flat_map(|&i| values[i * width..i * width + width].to_vec()).collect()
        };
        let classes = self.class_names.len();
        let as_u16 = |c: &u32| if (*c as usize) < classes { *c as u16 } else { NO_CLASS };
        let mut counts = vec![[0u64; 2]; classes];
        match &cloud.whole {
            Some(whole) => {
                for (which, counted) in [&whole.predicted, &whole.truth].into_iter().enumerate() {
                    for (&c, &count) in counted.range(..classes as u32) {
                        counts[c as usize][which] = count;
                    }
                }
            }
            None => {
                for (which, labels) in [&cloud.predicted, &cloud.truth].into_iter().enumerate() {
                    for &c in labels.iter().flatten() {
                        if let Some(count) = counts.get_mut(c as usize) {
                            count[which] += 1;
                        }
                    }
                }
            }
        }
        let labels = |labels: &Option<Vec<u32>>| {
            labels.as_ref().map(|l| base64(&shown.iter().flat_map(|&i| as_u16(&l[i]).to_le_bytes()).collect::<Vec<u8>>()))
        };
        let fields: Vec<serde_json::Value> =
            cloud.fields.iter().map(|(name, values)| serde_json::json!({ "name": name, "values": floats(&pick(values, 1)) })).collect();
        serde_json::json!({
            "name": cloud.name,
            "total": cloud.whole.as_ref().map_or(n, |w| w.points),
            "positions": floats(&pick(&cloud.positions, 3)),
            "predicted": labels(&cloud.predicted),
            "truth": labels(&cloud.truth),
            "fields": fields,
            "rgb": cloud.rgb.as_ref().map(|rgb| base64(&shown.iter().flat_map(|&i| rgb[i * 3..i * 3 + 3].to_vec()).collect::<Vec<u8>>())),
            "flow": cloud.flow.as_ref().map(|f| floats(&pick(f, 3))),
            "second": cloud.second.as_ref().map(|s| floats(&every_nth(s, 3))),
            "counts": counts,
        })
    }
}

/// The rows drawn of a cloud of `n` points: all, or every k-th so that at most
/// [`MAX_SHOWN_POINTS`] remain.
fn shown_rows(n: usize) -> Vec<usize> {
    let step = n.div_ceil(MAX_SHOWN_POINTS).max(1);
    (0..n).step_by(step).collect()
}

fn every_nth(values: &[f32], width: usize) -> Vec<f32> {
    shown_rows(values.len() / width).iter().flat_map(|&i| values[i * width..i * width + width].to_vec()).collect()
}

fn floats(values: &[f32]) -> String {
    base64(&values.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>())
}

/// Standard base64 with padding.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn escape(text: &str) -> String {
    let mut out = String::new();
    for c in text.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "html,body{margin:0;height:100%;overflow:hidden;background:#18181c;color:#ddd;font:13px sans-serif}\
#view{position:absolute;left:0;top:0}#side{position:absolute;right:0;top:0;width:260px;height:100%;overflow:auto;\
background:#222228;padding:8px;box-sizing:border-box}#side h1{font-size:15px;margin:0 0 8px}#side label{display:block;margin:6px 0}\
.row{display:flex;align-items:center;gap:6px;margin:3px 0}.swatch{width:14px;height:14px;display:inline-block;border:1px solid #000}\
.head{margin:8px 0;font-weight:bold}.help{color:#888}select{max-width:100%}";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_is_the_standard_one() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }

    #[test]
    fn a_large_cloud_is_subsampled_for_display_and_counted_whole() {
        let n = MAX_SHOWN_POINTS * 2 + 7;
        let rows = shown_rows(n);
        assert!(rows.len() <= MAX_SHOWN_POINTS && rows.len() > MAX_SHOWN_POINTS / 2);
        let page = ViewerPage {
            title: "a </script> title".into(),
            class_names: vec!["a".into(), "b".into()],
            colours: vec![[255, 0, 0], [0, 0, 255]],
            clouds: vec![ViewerCloud {
                name: "big".into(),
                positions: vec![0.0; n * 3],
                predicted: Some((0..n as u32).map(|i| i % 2).collect()),
                ..ViewerCloud::default()
            }],
        };
        let json = page.cloud_json(&page.clouds[0]);
        assert_eq!(json["total"], n);
        assert_eq!(json["counts"][0][0], n.div_ceil(2) as u64);
        let html = page.html();
        assert!(!html.contains("a </script> title") && html.contains("a &lt;/script&gt; title"));
    }

    fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("pccn-viewer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn a_file_read_in_chunks_keeps_the_shown_rows_and_counts_every_class() {
        let n = MAX_SHOWN_POINTS * 2 + 7;
        let text: String = std::iter::once("x y z class label\n".to_string())
            .chain((0..n).map(|i| format!("{i} {} 0.5 {} {}\n", i % 10, i % 3, i % 2)))
            .collect();
        let path = temp_file("chunks.txt", &text);
        let chunks = PointChunks::open(&path, &crate::io::ReadOptions::default()).unwrap();
        let streamed = ViewerCloud::from_chunks("chunks.txt", &chunks).unwrap();
        let whole = ViewerCloud::from_table("chunks.txt", &crate::io::read_point_file(&path, &Default::default()).unwrap()).unwrap();
        let page = |cloud: &ViewerCloud| ViewerPage {
            title: "t".into(),
            class_names: vec!["a".into(), "b".into(), "c".into()],
            colours: vec![[255, 0, 0]; 3],
            clouds: vec![cloud.clone()],
        };
        let (streamed_json, whole_json) = (page(&streamed).cloud_json(&streamed), page(&whole).cloud_json(&whole));
        // The same page: the same points drawn, the same totals and legend counts.
        assert_eq!(streamed_json, whole_json);
        assert_eq!(streamed_json["total"], n);
        assert_eq!(streamed_json["counts"][2], serde_json::json!([(n - 2).div_ceil(3), 0]));
        assert_eq!(streamed.positions.len() / 3, shown_rows(n).len());
        assert_eq!(streamed.classes().max(), Some(2));
    }

    #[test]
    fn a_bad_class_in_a_later_chunk_names_its_row_in_the_file() {
        let mut text: String = (0..100_000).map(|i| format!("{i} 0 0 {}\n", i % 4)).collect();
        text += "1 2 3 1.5\n";
        let path = temp_file("bad_class.txt", &text);
        let options = crate::io::ReadOptions { columns: Some(["x", "y", "z", "class"].map(String::from).to_vec()), format: None };
        let chunks = PointChunks::open(&path, &options).unwrap();
        let error = ViewerCloud::from_chunks("bad_class.txt", &chunks).unwrap_err().to_string();
        assert!(error.contains("bad_class.txt") && error.contains("row 100000") && error.contains("1.5"), "{error}");
    }
}
