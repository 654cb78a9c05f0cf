//! The viewer page in a real browser: headless Chromium opens a generated page and takes a
//! screenshot, each class's colour appears where its points are, and unticking a class in the
//! page's own legend (its checkbox clicked by the page, driven through the URL) removes the
//! colour. Skipped, with a notice, where no Chromium is installed (`.ci/run` installs Debian's).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::temp_dir;
use pccn::viz::{ViewerCloud, ViewerPage};

const COLOURS: [[u8; 3]; 3] = [[230, 40, 40], [40, 200, 60], [60, 90, 240]];

fn browser() -> Option<PathBuf> {
    ["chromium", "chromium-browser", "google-chrome"].iter().find_map(|name| {
        let found = Command::new("which").arg(name).output().ok()?;
        found.status.success().then(|| PathBuf::from(String::from_utf8_lossy(&found.stdout).trim()))
    })
}

/// Three classes on a plane, side by side along x: class 0 at x 0-1, 1 at 2-3, 2 at 4-5.
fn page() -> ViewerPage {
    let (mut positions, mut classes) = (Vec::new(), Vec::new());
    for class in 0..3u32 {
        for i in 0..40 {
            for j in 0..40 {
                positions.extend([class as f32 * 2.0 + i as f32 / 40.0, j as f32 / 40.0, 0.0]);
                classes.push(class);
            }
        }
    }
    ViewerPage {
        title: "three classes".into(),
        class_names: vec!["left".into(), "middle".into(), "right".into()],
        colours: COLOURS.to_vec(),
        clouds: vec![ViewerCloud {
            name: "plane".into(),
            positions,
            truth: Some(classes.clone()),
            predicted: Some(classes),
            ..ViewerCloud::default()
        }],
    }
}

/// A screenshot of `page` (with the URL fragment `fragment`): `(width, height, rgb)`.
fn screenshot(browser: &Path, page: &Path, fragment: &str, out: &Path) -> (usize, usize, Vec<u8>) {
    let url = format!("file://{}{fragment}", page.display());
    let status = Command::new(browser)
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--window-size=900,600", "--virtual-time-budget=10000"])
        .arg(format!("--screenshot={}", out.display()))
        .arg(&url)
        .output()
        .unwrap();
    assert!(out.is_file(), "no screenshot of {url}: {}", String::from_utf8_lossy(&status.stderr));
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(out).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buffer = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buffer).unwrap();
    let channels = info.color_type.samples();
    let rgb = buffer[..info.buffer_size()].chunks_exact(channels).flat_map(|p| [p[0], p[1], p[2]]).collect();
    (info.width as usize, info.height as usize, rgb)
}

/// Pixels of exactly `colour` left of the legend (the canvas), and their mean x.
fn pixels_of(image: &(usize, usize, Vec<u8>), colour: [u8; 3]) -> (usize, f64) {
    let (width, _, rgb) = image;
    let (mut count, mut x_sum) = (0, 0.0);
    for (i, p) in rgb.chunks_exact(3).enumerate() {
        if p == colour && i % width < width - 260 {
            count += 1;
            x_sum += (i % width) as f64;
        }
    }
    (count, if count > 0 { x_sum / count as f64 } else { f64::NAN })
}

#[test]
fn a_generated_page_shows_each_class_where_its_points_are_and_the_legend_hides_one() {
    let Some(browser) = browser() else {
        eprintln!("NOTICE: no Chromium installed (apt-get install chromium): the viewer's browser test is skipped");
        return;
    };
    let dir = temp_dir("viewer");
    let html = dir.join("page.html");
    std::fs::write(&html, page().html()).unwrap();

    let all = screenshot(&browser, &html, "", &dir.join("all.png"));
    let found: Vec<(usize, f64)> = COLOURS.iter().map(|&c| pixels_of(&all, c)).collect();
    for (class, (count, _)) in found.iter().enumerate() {
        assert!(*count > 500, "class {class}: {count} pixels of its colour");
    }
    assert!(found[0].1 < found[1].1 && found[1].1 < found[2].1, "left, middle, right on the screen: {found:?}");

    // The middle class unticked through the legend: its colour is gone, the others stay.
    let hidden = screenshot(&browser, &html, "#toggle=1", &dir.join("hidden.png"));
    assert_eq!(pixels_of(&hidden, COLOURS[1]).0, 0, "the hidden class is not drawn");
    for class in [0, 2] {
        assert!(pixels_of(&hidden, COLOURS[class]).0 > 500, "class {class} still drawn");
    }
    std::fs::remove_dir_all(&dir).ok();
}
