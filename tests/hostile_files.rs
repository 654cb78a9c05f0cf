//! Hostile files: every reader of outside files gets the real samples in `../shared/data` and
//! small generated files with seeded damage (see `common/mutation.rs`) and hand-made hostile
//! headers. Each case must end in success or an error naming the damaged file; a panic, a
//! single allocation above 64 x the case's bytes + 64 MiB, or a case running a minute fails.
//!
//! `PCCN_MUTATION_CASES=N` runs N seeded cases per reader (default 400; the hand-made cases
//! always run), `PCCN_MUTATION_SEED=S` draws another set. One test per reader family.

mod common;
#[path = "common/guard.rs"]
mod guard;
#[path = "common/mutation.rs"]
mod mutation;

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mutation::{Layout, damage};
use pccn::rng::SplitMix64;

#[global_allocator]
static ALLOCATOR: guard::Guarded = guard::Guarded;

/// Seeded cases per reader family when `PCCN_MUTATION_CASES` is not set.
const DEFAULT_CASES: usize = 400;

/// Why a read is not a pass.
enum Bad {
    /// The reader refused the file (its error message).
    Refused(String),
    /// The reader accepted the file but gave something inconsistent (a reader defect).
    Wrong(String),
}

type Read = Box<dyn Fn(&Path) -> Result<(), Bad>>;

fn refused(e: impl std::fmt::Display) -> Bad {
    Bad::Refused(e.to_string())
}

fn wrong(message: impl Into<String>) -> Bad {
    Bad::Wrong(message.into())
}

/// One file of a sample.
struct SampleFile {
    /// Path inside the sample's folder.
    rel: String,
    bytes: Vec<u8>,
    layout: Layout,
    /// False for files the sample needs whole (damage goes elsewhere).
    damageable: bool,
}

fn file(rel: &str, bytes: Vec<u8>, layout: Layout) -> SampleFile {
    SampleFile { rel: rel.to_string(), bytes, layout, damageable: true }
}

/// Files read together by one reader call, given the sample's folder.
struct Sample {
    name: String,
    files: Vec<SampleFile>,
    read: Read,
}

fn sample(name: impl Into<String>, files: Vec<SampleFile>, read: impl Fn(&Path) -> Result<(), Bad> + 'static) -> Sample {
    Sample { name: name.into(), files, read: Box::new(read) }
}

/// A hand-made hostile case: file `file` of sample `sample` replaced by `bytes`.
struct Fixed {
    sample: usize,
    file: usize,
    what: String,
    bytes: Vec<u8>,
}

struct Family {
    name: &'static str,
    dir: PathBuf,
    samples: Vec<Sample>,
    fixed: Vec<Fixed>,
}

impl Family {
    fn new(name: &'static str) -> Family {
        let dir = std::env::temp_dir().join(format!("pccn-hostile-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Family { name, dir, samples: Vec::new(), fixed: Vec::new() }
    }

    /// The folder sample `name` lives in.
    fn sample_dir(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    fn add(&mut self, sample: Sample) -> usize {
        self.samples.push(sample);
        self.samples.len() - 1
    }

    /// A hand-made case for the first file of `sample`.
    fn fixed(&mut self, sample: usize, what: impl Into<String>, bytes: impl Into<Vec<u8>>) {
        self.fixed.push(Fixed { sample, file: 0, what: what.into(), bytes: bytes.into() });
    }
}

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// A seed for case `case` of `family` (FNV-1a of the name, mixed with the case and the base seed).
fn case_seed(family: &str, case: usize, base: u64) -> u64 {
    let name = family.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
    SplitMix64::new(name ^ base.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (case as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)).next_u64()
}

fn write_if_changed(path: &Path, bytes: &[u8]) {
    if std::fs::read(path).ok().as_deref() == Some(bytes) {
        return;
    }
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, bytes).unwrap();
}

/// True when `message` points at a line: `line N` or `path:N:M`.
fn names_a_line(message: &str) -> bool {
    let b = message.as_bytes();
    let digits = |mut i: usize| {
        let start = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        (i > start).then_some(i)
    };
    message.contains("line ")
        || (0..b.len()).any(|i| b[i] == b':' && digits(i + 1).is_some_and(|j| b.get(j) == Some(&b':') && digits(j + 1).is_some()))
}

#[derive(Default)]
struct Tally {
    cases: usize,
    fixed: usize,
    refused_whole: usize,
    read: usize,
    refused: usize,
    refused_naming_a_line: usize,
    caught_inside: usize,
    /// The largest single allocation, and the bytes of its case's files.
    largest: (usize, usize),
    slowest: Duration,
    failures: Vec<String>,
    /// Distinct messages (digits dropped), for `PCCN_MUTATION_VERBOSE=1`.
    messages: std::collections::BTreeMap<String, usize>,
}

/// `message` without its folder and digits, so messages of one kind fall together.
fn message_kind(message: &str, dir: &Path) -> String {
    let message = message.replace(&dir.display().to_string(), "");
    let message = message.split(", found").next().unwrap_or_default();
    message.chars().filter(|c| !c.is_ascii_digit()).take(120).collect()
}

/// Runs the family's hand-made cases and `PCCN_MUTATION_CASES` seeded ones; panics listing the
/// failures.
fn run(family: Family) {
    let _serial = guard::serial();
    let started = Instant::now();
    let cases = env_number("PCCN_MUTATION_CASES", DEFAULT_CASES as u64) as usize;
    let base_seed = env_number("PCCN_MUTATION_SEED", 1);
    let failures_dir = std::env::temp_dir().join("pccn-hostile-failures").join(family.name);
    let mut tally = Tally::default();

    // Every sample reads whole before it is damaged.
    for s in &family.samples {
        let dir = family.sample_dir(&s.name);
        for f in &s.files {
            write_if_changed(&dir.join(&f.rel), &f.bytes);
        }
        // A few real samples are refused whole (a PLY with an empty header, an experiment whose
        // data folder is not here); they still seed damaged cases.
        match guard::watch(&s.name, usize::MAX, || (s.read)(&dir)).result {
            Ok(Ok(())) => {}
            Ok(Err(Bad::Refused(m))) if m.contains(&*dir.to_string_lossy()) => tally.refused_whole += 1,
            Ok(Err(Bad::Refused(m) | Bad::Wrong(m))) | Err(m) => {
                panic!("{}: the undamaged sample `{}` does not read: {m}", family.name, s.name)
            }
        }
    }
    let mut dirty: HashSet<PathBuf> = HashSet::new();

    let mut one_case = |label: String, s: &Sample, damaged: Vec<(usize, Vec<u8>)>, tally: &mut Tally| {
        let dir = family.sample_dir(&s.name);
        for (i, f) in s.files.iter().enumerate() {
            let path = dir.join(&f.rel);
            if let Some((_, bytes)) = damaged.iter().find(|(d, _)| *d == i) {
                std::fs::write(&path, bytes).unwrap();
                dirty.insert(path);
            } else if dirty.remove(&path) {
                std::fs::write(&path, &f.bytes).unwrap();
            }
        }
        let total: usize =
            s.files.iter().enumerate().map(|(i, f)| damaged.iter().find(|(d, _)| *d == i).map_or(f.bytes.len(), |(_, b)| b.len())).sum();
        let limit = 64 * total + (64 << 20);
        let watched = guard::watch(&label, limit, || (s.read)(&dir));
        if let (Ok(show), Ok(Err(Bad::Refused(m) | Bad::Wrong(m)))) = (std::env::var("PCCN_MUTATION_SHOW"), &watched.result)
            && m.contains(&show)
        {
            eprintln!("{label}\n    {m}");
        }
        tally.caught_inside += watched.caught_inside.len();
        for panic in &watched.caught_inside {
            *tally.messages.entry(format!("caught inside: {}", message_kind(panic, &dir))).or_default() += 1;
        }
        if watched.largest_allocation > tally.largest.0 {
            tally.largest = (watched.largest_allocation, total);
        }
        tally.slowest = tally.slowest.max(watched.elapsed);
        let damaged_paths: Vec<String> = damaged.iter().map(|(i, _)| dir.join(&s.files[*i].rel).display().to_string()).collect();
        let mut problems = Vec::new();
        match watched.result {
            Err(panic) => problems.push(format!("panicked: {panic}")),
            Ok(Ok(())) => tally.read += 1,
            Ok(Err(Bad::Wrong(message))) => problems.push(format!("read, but wrong: {message}")),
            Ok(Err(Bad::Refused(message))) => {
                tally.refused += 1;
                tally.refused_naming_a_line += names_a_line(&message) as usize;
                *tally.messages.entry(message_kind(&message, &dir)).or_default() += 1;
                if !damaged_paths.iter().any(|p| message.contains(p.as_str())) {
                    problems.push(format!("the error does not name the damaged file: {message}"));
                }
            }
        }
        if watched.largest_allocation > limit {
            problems.push(format!(
                "one allocation of {} bytes, above the limit of {limit} (64 x {total} bytes + 64 MiB)",
                watched.largest_allocation
            ));
        }
        if watched.elapsed > Duration::from_secs(1) {
            eprintln!("hostile_files: slow case ({:.1} s): {label}", watched.elapsed.as_secs_f64());
        }
        if watched.elapsed > Duration::from_secs(10) {
            problems.push(format!("took {:.1} s", watched.elapsed.as_secs_f64()));
        }
        if !problems.is_empty() {
            let keep = failures_dir.join(tally.failures.len().to_string());
            for (i, bytes) in &damaged {
                let path = keep.join(&s.files[*i].rel);
                std::fs::create_dir_all(path.parent().unwrap()).unwrap();
                std::fs::write(&path, bytes).unwrap();
            }
            tally.failures.push(format!("{label}\n    {}\n    damaged files kept in {}", problems.join("\n    "), keep.display()));
        }
    };

    for fixed in &family.fixed {
        let s = &family.samples[fixed.sample];
        let label = format!("{} fixed `{}`: {} {}", family.name, s.name, s.files[fixed.file].rel, fixed.what);
        tally.fixed += 1;
        one_case(label, s, vec![(fixed.file, fixed.bytes.clone())], &mut tally);
    }
    for case in 0..cases {
        let seed = case_seed(family.name, case, base_seed);
        let mut rng = SplitMix64::new(seed);
        let s = &family.samples[rng.below(family.samples.len())];
        let candidates: Vec<usize> = (0..s.files.len()).filter(|&i| s.files[i].damageable).collect();
        let mut targets = vec![candidates[rng.below(candidates.len())]];
        if candidates.len() > 1 && rng.below(6) == 0 {
            let other = candidates[rng.below(candidates.len())];
            if other != targets[0] {
                targets.push(other);
            }
        }
        let mut what = Vec::new();
        let damaged: Vec<(usize, Vec<u8>)> = targets
            .iter()
            .map(|&i| {
                let f = &s.files[i];
                let (bytes, did) = damage(&f.bytes, &f.layout, &mut rng);
                what.push(format!("{}: {did}", f.rel));
                (i, bytes)
            })
            .collect();
        let label = format!("{} case {case} (seed {seed:#x}) `{}`: {}", family.name, s.name, what.join(" | "));
        tally.cases += 1;
        one_case(label, s, damaged, &mut tally);
    }
    let _ = std::fs::remove_dir_all(&family.dir);
    eprintln!(
        "hostile_files {}: {} samples ({} refused whole), {} hand-made + {} seeded cases in {:.1} s: {} read, {} refused ({} naming a line), {} panics caught inside the reader, largest allocation {:.1} MiB (case of {:.2} MiB), slowest case {:.0} ms, {} failures",
        family.name,
        family.samples.len(),
        tally.refused_whole,
        tally.fixed,
        tally.cases,
        started.elapsed().as_secs_f64(),
        tally.read,
        tally.refused,
        tally.refused_naming_a_line,
        tally.caught_inside,
        tally.largest.0 as f64 / (1 << 20) as f64,
        tally.largest.1 as f64 / (1 << 20) as f64,
        tally.slowest.as_secs_f64() * 1000.0,
        tally.failures.len()
    );
    if env_number("PCCN_MUTATION_VERBOSE", 0) > 0 {
        for (kind, count) in &tally.messages {
            eprintln!("  {count:6}  {kind}");
        }
    }
    if !tally.failures.is_empty() {
        let shown: Vec<&String> = tally.failures.iter().take(25).collect();
        panic!(
            "{}: {} of {} cases failed; the first {}:\n{}",
            family.name,
            tally.failures.len(),
            tally.fixed + tally.cases,
            shown.len(),
            shown.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n")
        );
    }
}

/// Files under `dir` (recursively) whose name ends with `suffix`, sorted.
fn files_under(dir: &Path, suffix: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.to_string_lossy().ends_with(suffix) {
                found.push(path);
            }
        }
    }
    found.sort();
    found
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `name` made safe as a folder name.
fn folder_name(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '_' }).collect()
}

/// Offset just after the first `n` lines.
fn after_lines(bytes: &[u8], n: usize) -> usize {
    bytes.iter().enumerate().filter(|(_, b)| **b == b'\n').nth(n.saturating_sub(1)).map_or(bytes.len(), |(i, _)| i + 1)
}

// ---------------------------------------------------------------------------------------------
// OFF meshes

fn off_read(path: &Path) -> Result<(), Bad> {
    let mesh = pccn::io::read_off(path).map_err(refused)?;
    if let Some(t) = mesh.triangles.iter().find(|t| t.iter().any(|&i| i as usize >= mesh.vertices.len())) {
        return Err(wrong(format!("triangle {t:?} indexes past {} vertices", mesh.vertices.len())));
    }
    if mesh.vertices.iter().flatten().any(|v| !v.is_finite()) {
        return Err(wrong("a vertex is not finite"));
    }
    let _ = mesh.sample_surface(16, 1);
    Ok(())
}

fn off_layout(bytes: &[u8]) -> Layout {
    // `OFF` alone on its line, then the counts; or the counts glued to it.
    let first = after_lines(bytes, 1);
    let glued = bytes[..first].iter().any(u8::is_ascii_digit);
    Layout::text_header(if glued { first } else { after_lines(bytes, 2) })
}

#[test]
fn off_meshes() {
    let mut family = Family::new("off");
    let generated: Vec<(&str, String)> = vec![
        ("quad.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n3 0 1 2\n".into()),
        ("glued.off", "OFF4 2 0\n# a comment\n\n0 0 0\n1 0 0\n1 1 0\n0 1 0  # trailing\n4 0 1 2 3 255 0 0\n3 0 1 2\n".into()),
        ("crlf.off", "OFF\r\n3 1 0\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n".into()),
        ("grid.off", {
            let n = 12;
            let mut text = format!("OFF\n{} {} 0\n", n * n, (n - 1) * (n - 1));
            for i in 0..n * n {
                text += &format!("{:.6} {:.6} {:.6}\n", (i % n) as f32 * 0.1, (i / n) as f32 * 0.1, ((i * 7) % 5) as f32 * 0.01);
            }
            for r in 0..n - 1 {
                for c in 0..n - 1 {
                    let a = r * n + c;
                    text += &format!("4 {} {} {} {}\n", a, a + 1, a + n + 1, a + n);
                }
            }
            text
        }),
    ];
    for (name, text) in &generated {
        let dir = family.sample_dir(name);
        let rel = name.to_string();
        family.add(sample(*name, vec![file(name, text.clone().into_bytes(), off_layout(text.as_bytes()))], move |_| {
            off_read(&dir.join(&rel))
        }));
    }
    if let Some(root) = common::shared_data("modelnet") {
        for path in files_under(&root, ".off") {
            let name = folder_name(&path.strip_prefix(&root).unwrap().to_string_lossy());
            let bytes = read(&path);
            let dir = family.sample_dir(&name);
            family.add(sample(name, vec![file("mesh.off", bytes.clone(), off_layout(&bytes))], move |_| off_read(&dir.join("mesh.off"))));
        }
    }
    let tri = "0 0 0\n1 0 0\n0 1 0\n";
    for header in [
        "OFF 999999999999 1 0\n",
        "OFF\n999999999999 1 0\n",
        "OFF\n4000000000 4000000000 0\n",
        "OFF\n3 4000000000 0\n",
        "OFF\n3 18446744073709551615 0\n",
        "OFF\n18446744073709551615 18446744073709551615 0\n",
        "OFF\n18446744073709551616 1 0\n",
        "OFF\n-1 1 0\n",
        "OFF\n3 -1 0\n",
        "OFF\nx 1 0\n",
        "OFF\n3\n",
        "OFF\n",
        "OFF",
        "",
        "OFF\n0 0 0\n",
        "\u{feff}OFF\n3 1 0\n",
    ] {
        family.fixed(0, format!("header {header:?}"), format!("{header}{tri}3 0 1 2\n"));
    }
    for (what, body) in [
        ("face of 4e9 vertices", format!("OFF\n3 1 0\n{tri}4000000000 0 1 2\n")),
        ("face of u64::MAX vertices", format!("OFF\n3 1 0\n{tri}18446744073709551615 0 1 2\n")),
        ("index 4e9", format!("OFF\n3 1 0\n{tri}3 0 1 4000000000\n")),
        ("index -1", format!("OFF\n3 1 0\n{tri}3 0 1 -1\n")),
        ("NaN vertex", "OFF\n3 1 0\nNaN 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_string()),
        ("infinite vertex", "OFF\n3 1 0\ninf 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_string()),
        ("1e39 vertex", "OFF\n3 1 0\n1e39 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_string()),
        ("a replacement character in a vertex", "OFF\n3 1 0\n0 0 0\n1 \u{fffd} 0\n0 1 0\n3 0 1 2\n".to_string()),
    ] {
        family.fixed(0, what, body);
    }
    let mut latin1 = b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_vec();
    latin1[14] = 0xe9;
    family.fixed(0, "a Latin-1 byte in a vertex line", latin1);
    run(family);
}

// ---------------------------------------------------------------------------------------------
// S3DIS annotation text (and the binary room cache)

fn s3dis_room_check(room: &pccn::data::S3disRoom) -> Result<(), Bad> {
    let n = room.labels.len();
    if room.positions.len() != 3 * n || room.colours.len() != 3 * n {
        return Err(wrong(format!("{} labels, {} positions, {} colours", n, room.positions.len(), room.colours.len())));
    }
    Ok(())
}

fn s3dis_text(rng: &mut SplitMix64, lines: usize) -> Vec<u8> {
    let mut text = String::new();
    for _ in 0..lines {
        text += &format!(
            "{:.3} {:.3} {:.3} {} {} {}\n",
            rng.uniform_in(-5.0, 5.0),
            rng.uniform_in(-5.0, 5.0),
            rng.uniform_in(0.0, 3.0),
            rng.below(256),
            rng.below(256),
            rng.below(256)
        );
    }
    text.into_bytes()
}

#[test]
fn s3dis_annotations() {
    let mut family = Family::new("s3dis");
    let mut rng = SplitMix64::new(14);
    let small = s3dis_text(&mut rng, 40);
    let room_files = |rng: &mut SplitMix64| {
        vec![
            file("Area_9/office_1/Annotations/chair_1.txt", s3dis_text(rng, 60), Layout::TEXT),
            file("Area_9/office_1/Annotations/table_1.txt", s3dis_text(rng, 30), Layout::TEXT),
            file("Area_9/office_1/Annotations/stairs_1.txt", s3dis_text(rng, 20), Layout::TEXT),
        ]
    };
    let dir = family.sample_dir("annotation");
    let one = family.add(sample("annotation", vec![file("chair_1.txt", small.clone(), Layout::TEXT)], move |_| {
        let (p, c) = pccn::data::read_s3dis_annotation(&dir.join("chair_1.txt")).map_err(refused)?;
        if p.len() != c.len() || p.len() % 3 != 0 {
            return Err(wrong(format!("{} positions, {} colours", p.len(), c.len())));
        }
        Ok(())
    }));
    for skip in [false, true] {
        let name = format!("room-skip-{skip}");
        let dir = family.sample_dir(&name);
        family.add(sample(name, room_files(&mut rng), move |_| {
            s3dis_room_check(&pccn::data::read_s3dis_room(&dir.join("Area_9/office_1"), skip).map_err(refused)?)
        }));
    }
    // The binary cache of a room: written by the reader itself, then damaged (the annotation
    // files stay whole, so the cache stays current).
    {
        let name = "room-cache";
        let dir = family.sample_dir(name);
        let mut files = room_files(&mut rng);
        for f in &mut files {
            f.damageable = false;
            write_if_changed(&dir.join(&f.rel), &f.bytes);
        }
        let (room, cache) = (dir.join("Area_9/office_1"), dir.join("cache"));
        pccn::data::read_s3dis_room_cached(&room, &cache, false).unwrap();
        let bytes_of_cache = read(&cache.join("Area_9/office_1.bin"));
        files.push(file("cache/Area_9/office_1.bin", bytes_of_cache.clone(), Layout::binary(24, 4)));
        let cache_sample = family.add(sample(name, files, move |_| {
            s3dis_room_check(&pccn::data::read_s3dis_room_cached(&room, &cache, false).map_err(refused)?.0)
        }));
        // A point count 2^62 too large: 28 bytes a point wraps it around to the file's length.
        let mut wrapped = bytes_of_cache.clone();
        let n = u64::from_le_bytes(wrapped[16..24].try_into().unwrap()) + (1 << 62);
        wrapped[16..24].copy_from_slice(&n.to_le_bytes());
        let last = family.samples[cache_sample].files.len() - 1;
        family.fixed.push(Fixed { sample: cache_sample, file: last, what: "point count + 2^62".into(), bytes: wrapped });
    }
    if let Some(root) = common::shared_data("s3dis") {
        for path in files_under(&root, ".txt") {
            let name = folder_name(&path.strip_prefix(&root).unwrap().to_string_lossy());
            let dir = family.sample_dir(&name);
            let rel = path.file_name().unwrap().to_string_lossy().into_owned();
            let file_name = rel.clone();
            family.add(sample(name, vec![file(&rel, read(&path), Layout::TEXT)], move |_| {
                let (p, c) = pccn::data::read_s3dis_annotation(&dir.join(&file_name)).map_err(refused)?;
                if p.len() != c.len() || p.len() % 3 != 0 {
                    return Err(wrong(format!("{} positions, {} colours", p.len(), c.len())));
                }
                Ok(())
            }));
        }
        let hallway = root.join("Area_1/hallway_1");
        if hallway.is_dir() {
            let files = files_under(&hallway, ".txt")
                .iter()
                .map(|p| file(&format!("Area_1/hallway_1/{}", p.strip_prefix(&hallway).unwrap().display()), read(p), Layout::TEXT))
                .collect();
            let dir = family.sample_dir("hallway_1");
            family.add(sample("hallway_1", files, move |_| {
                s3dis_room_check(&pccn::data::read_s3dis_room(&dir.join("Area_1/hallway_1"), false).map_err(refused)?)
            }));
        }
    }
    for (what, text) in [
        ("six NaN", b"NaN NaN NaN NaN NaN NaN\n".to_vec()),
        ("infinite", b"inf 0 0 0 0 0\n".to_vec()),
        ("seven values", b"1 2 3 4 5 6 7\n".to_vec()),
        ("blank lines only", b"\n\n\n".to_vec()),
        ("a 1 MB line", vec![b'7'; 1 << 20]),
        ("NUL bytes", vec![0u8; 4096]),
        ("a stray byte inside a number", b"1.0 2.0 3.0\x1f1 4 5 6\n".to_vec()),
    ] {
        family.fixed(one, what, text);
    }
    run(family);
}

// ---------------------------------------------------------------------------------------------
// Velodyne scans and SemanticKITTI labels

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn scan_read(dir: &Path) -> Result<(), Bad> {
    let scan = pccn::data::read_scan(&dir.join("scan.bin"), Some(&dir.join("scan.label"))).map_err(refused)?;
    let n = scan.len();
    if scan.points.len() != 4 * n || scan.semantic.as_ref().map(Vec::len) != Some(n) || scan.instance.as_ref().map(Vec::len) != Some(n) {
        return Err(wrong(format!("{} values for {n} points, labels {:?}", scan.points.len(), scan.semantic.as_ref().map(Vec::len))));
    }
    Ok(())
}

fn bin_read(dir: &Path) -> Result<(), Bad> {
    let table = pccn::io::read_point_file(&dir.join("scan.bin"), &Default::default()).map_err(refused)?;
    let positions = table.positions().map_err(refused)?;
    if positions.len() != 3 * table.len() {
        return Err(wrong("positions do not match the point count"));
    }
    Ok(())
}

#[test]
fn velodyne_scans_and_labels() {
    let mut family = Family::new("velodyne");
    let mut rng = SplitMix64::new(3);
    let points = f32_bytes(&rng.uniform_vec(64 * 4, -40.0, 40.0));
    let labels: Vec<u8> = (0..64u32).flat_map(|i| (((i % 7) * 10) | (i << 16)).to_le_bytes()).collect();
    let small = family.add(sample(
        "generated",
        vec![file("scan.bin", points.clone(), Layout::binary(0, 16)), file("scan.label", labels, Layout::binary(0, 4))],
        scan_read,
    ));
    let small_bin = family.add(sample("generated-bin", vec![file("scan.bin", points, Layout::binary(0, 16))], bin_read));
    if let Some(root) = common::shared_data("semantic_kitti/sequences/00") {
        for frame in ["000000", "000001", "000002"] {
            let files = vec![
                file("scan.bin", read(&root.join(format!("velodyne/{frame}.bin"))), Layout::binary(0, 16)),
                file("scan.label", read(&root.join(format!("labels/{frame}.label"))), Layout::binary(0, 4)),
            ];
            family.add(sample(format!("semantic-kitti-{frame}"), files, scan_read));
        }
    }
    if let Some(root) = common::shared_data("kitti_tracking/training/velodyne/0001") {
        family.add(sample(
            "kitti-tracking-000000",
            vec![file("scan.bin", read(&root.join("000000.bin")), Layout::binary(0, 16))],
            bin_read,
        ));
    }
    for (what, bytes) in [("empty", vec![]), ("15 bytes", vec![0u8; 15]), ("17 bytes", vec![0u8; 17])] {
        family.fixed(small, what, bytes.clone());
        family.fixed(small_bin, what, bytes);
    }
    family.fixed.push(Fixed { sample: small, file: 1, what: "3-byte label file".into(), bytes: vec![0; 3] });
    family.fixed.push(Fixed { sample: small, file: 1, what: "one label too few".into(), bytes: vec![0; 63 * 4] });
    run(family);
}

// ---------------------------------------------------------------------------------------------
// .npy arrays, HPLFlowNet pairs and .npy point files

/// A `.npy` file with a raw header dict (padded so the data starts on 64 bytes) and data.
fn npy(dict: &str, data: &[u8]) -> Vec<u8> {
    let mut dict = dict.to_string();
    let unpadded = 10 + dict.len() + 1;
    dict.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    dict.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend((dict.len() as u16).to_le_bytes());
    bytes.extend(dict.as_bytes());
    bytes.extend(data);
    bytes
}

fn npy_f32(shape: &str, values: &[f32]) -> Vec<u8> {
    npy(&format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}"), &f32_bytes(values))
}

/// Where a `.npy` file's data starts, and its rows' size.
fn npy_layout(bytes: &[u8], row: usize) -> Layout {
    let start = match bytes.get(6) {
        Some(1) => 10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize,
        _ => 12 + u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize,
    };
    Layout::binary(start, row)
}

fn flow_read(dir: &Path) -> Result<(), Bad> {
    let pair = pccn::data::read_flow_pair(dir).map_err(refused)?;
    let n = pair.len();
    if pair.source.len() != 3 * n || pair.target.len() != 3 * n || pair.flow.len() != 3 * n {
        return Err(wrong(format!("{} source, {} target, {} flow values", pair.source.len(), pair.target.len(), pair.flow.len())));
    }
    Ok(())
}

/// `read_npy`, then the same file as a point file.
fn npy_read(dir: &Path) -> Result<(), Bad> {
    let path = dir.join("array.npy");
    let array = pccn::io::read_npy(&path).map_err(refused)?;
    let len = match &array.data {
        pccn::io::NpyData::F32(v) => v.len(),
        pccn::io::NpyData::F64(v) => v.len(),
        pccn::io::NpyData::I64(v) => v.len(),
    };
    let count = array.shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
    if count != Some(len) {
        return Err(wrong(format!("shape {:?} but {len} elements", array.shape)));
    }
    let table = pccn::io::read_point_file(&path, &Default::default()).map_err(refused)?;
    if table.has("x") {
        let positions = table.positions().map_err(refused)?;
        if positions.len() != 3 * table.len() {
            return Err(wrong("positions do not match the point count"));
        }
    }
    Ok(())
}

#[test]
fn npy_arrays_and_flow_pairs() {
    let mut family = Family::new("npy");
    let mut rng = SplitMix64::new(5);
    let pc1 = rng.uniform_vec(40 * 3, -10.0, 10.0);
    let pc2: Vec<f32> = pc1.iter().map(|v| v + 0.25).collect();
    let (a, b) = (npy_f32("(40, 3)", &pc1), npy_f32("(40, 3)", &pc2));
    let pair = family.add(sample(
        "generated-pair",
        vec![file("pc1.npy", a.clone(), npy_layout(&a, 12)), file("pc2.npy", b.clone(), npy_layout(&b, 12))],
        flow_read,
    ));
    let six = npy_f32("(8, 6)", &rng.uniform_vec(48, 0.0, 255.0));
    let f64s = npy(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (10, 3), }",
        &(0..30).flat_map(|i| (i as f64 * 0.5).to_le_bytes()).collect::<Vec<_>>(),
    );
    let i64s = npy(
        "{'descr': '<i8', 'fortran_order': False, 'shape': (5, 4), }",
        &(0..20i64).flat_map(|i| (i - 3).to_le_bytes()).collect::<Vec<_>>(),
    );
    let mut v2 = b"\x93NUMPY\x02\x00".to_vec();
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': (4, 3), }}{}\n", " ".repeat(52 - 12));
    v2.extend((dict.len() as u32).to_le_bytes());
    v2.extend(dict.as_bytes());
    v2.extend(f32_bytes(&[1.0; 12]));
    let mut arrays = Vec::new();
    for (name, bytes, row) in [("six-columns", six, 24), ("float64", f64s, 24), ("int64", i64s, 32), ("version-2", v2, 12)] {
        let dir = family.sample_dir(name);
        let layout = npy_layout(&bytes, row);
        arrays.push(family.add(sample(name, vec![file("array.npy", bytes, layout)], move |_| npy_read(&dir))));
    }
    if let Some(root) = common::shared_data("flyingthings3d_hpl/train") {
        for dir in pccn::io::sorted_entries(&root).unwrap() {
            let name = format!("flyingthings-{}", dir.file_name().unwrap().to_string_lossy());
            let (a, b) = (read(&dir.join("pc1.npy")), read(&dir.join("pc2.npy")));
            let files = vec![file("pc1.npy", a.clone(), npy_layout(&a, 12)), file("pc2.npy", b.clone(), npy_layout(&b, 12))];
            family.add(sample(name, files, flow_read));
        }
        let smallest = root.join("0004164/pc1.npy");
        if smallest.is_file() {
            let bytes = read(&smallest);
            let dir = family.sample_dir("flyingthings-as-points");
            let layout = npy_layout(&bytes, 12);
            family.add(sample("flyingthings-as-points", vec![file("array.npy", bytes, layout)], move |_| npy_read(&dir)));
        }
    }
    let header = |shape: &str| format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    let hostile: Vec<(String, Vec<u8>)> = vec![
        ("shape (999999999999, 3), no data".into(), npy(&header("(999999999999, 3)"), &[])),
        // 2^62 x 4 elements = 2^64: a product that wraps to 0 would pass an empty file.
        ("shape (4611686018427387904, 4), no data".into(), npy(&header("(4611686018427387904, 4)"), &[])),
        // 3 x 6148914691236517206 wraps to 2 elements.
        ("shape (6148914691236517206, 3), 8 bytes".into(), npy(&header("(6148914691236517206, 3)"), &[0; 8])),
        ("shape (4611686018427387905, 3), 12 bytes".into(), npy(&header("(4611686018427387905, 3)"), &[0; 12])),
        ("shape (18446744073709551616, 3)".into(), npy(&header("(18446744073709551616, 3)"), &[0; 12])),
        ("shape (-1, 3)".into(), npy(&header("(-1, 3)"), &[0; 12])),
        ("shape (x, 3)".into(), npy(&header("(x, 3)"), &[0; 12])),
        ("shape ()".into(), npy(&header("()"), &[0; 4])),
        ("shape (3,)".into(), npy(&header("(3,)"), &[0; 12])),
        ("shape (0, 3)".into(), npy(&header("(0, 3)"), &[])),
        ("shape (1, 3, 1)".into(), npy(&header("(1, 3, 1)"), &[0; 12])),
        ("shape without parentheses".into(), npy("{'descr': '<f4', 'fortran_order': False, 'shape': 3, }", &[0; 12])),
        ("NaN and infinity".into(), npy_f32("(2, 3)", &[f32::NAN, 0.0, 0.0, f32::INFINITY, f32::NEG_INFINITY, 1.0])),
        ("descr <f2".into(), npy("{'descr': '<f2', 'fortran_order': False, 'shape': (1, 3), }", &[0; 6])),
        ("descr >f4".into(), npy("{'descr': '>f4', 'fortran_order': False, 'shape': (1, 3), }", &[0; 12])),
        ("descr |O".into(), npy("{'descr': '|O', 'fortran_order': False, 'shape': (1, 3), }", &[0; 24])),
        ("Fortran order".into(), npy("{'descr': '<f4', 'fortran_order': True, 'shape': (1, 3), }", &[0; 12])),
        ("no descr".into(), npy("{'fortran_order': False, 'shape': (1, 3), }", &[0; 12])),
        ("header length past the end".into(), [b"\x93NUMPY\x01\x00\xff\xff".as_slice(), b"{'descr'"].concat()),
        ("version 2, header length u32::MAX".into(), [b"\x93NUMPY\x02\x00\xff\xff\xff\xff".as_slice(), b"{'descr'"].concat()),
        ("version 2, 10 bytes".into(), b"\x93NUMPY\x02\x00\x10\x00".to_vec()),
        ("version 3, short".into(), b"\x93NUMPY\x03\x00\x00".to_vec()),
        ("magic only".into(), b"\x93NUMPY".to_vec()),
        (
            "header not UTF-8".into(),
            npy("{'descr': '<f4', 'fortran_order': False, 'shape': (1, 3), '\u{fffd}': 1}", &[0; 12])
                .into_iter()
                .map(|b| if b == 0xbd { 0xff } else { b })
                .collect(),
        ),
    ];
    for (what, bytes) in hostile {
        family.fixed(pair, what.clone(), bytes.clone());
        family.fixed(arrays[0], what, bytes);
    }
    run(family);
}

// ---------------------------------------------------------------------------------------------
// KITTI calibration, poses, oxts and tracklets

#[test]
fn kitti_calib_oxts_tracklets_poses() {
    let mut family = Family::new("kitti");
    type Reader = fn(&Path) -> Result<(), Bad>;
    let readers: [(&str, Reader); 5] = [
        ("calib.txt", |p| pccn::data::read_velodyne_to_camera(p).map(|_| ()).map_err(refused)),
        ("poses.txt", |p| pccn::data::read_poses(p).map(|_| ()).map_err(refused)),
        ("tracking_calib.txt", |p| pccn::data::read_tracking_calib(p).map(|_| ()).map_err(refused)),
        ("oxts.txt", |p| pccn::data::read_oxts_poses(p).map(|_| ()).map_err(refused)),
        ("tracklets.txt", |p| pccn::data::read_tracklets(p).map(|_| ()).map_err(refused)),
    ];
    let m = "1 0 0 0.5 0 1 0 -0.25 0 0 1 2";
    let generated = [
        format!("P0: {m}\nTr: {m}\n"),
        format!("{m}\n{m}\n\n{m}\n"),
        format!("P0: {m}\nR_rect 1 0 0 0 1 0 0 0 1\nTr_velo_cam {m}\nTr_imu_velo {m}\n"),
        "49.011 8.422 112.8 0.02 -0.01 -1.2 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24\n\
         49.012 8.423 112.9 0.03 -0.02 -1.1 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24\n"
            .to_string(),
        "0 0 Car 0 0 -1.5 100 150 200 250 1.5 1.6 4.0 2.0 1.7 10.0 0.1\n\
         0 -1 DontCare -1 -1 -10 0 0 1 1 -1 -1 -1 -1000 -1000 -1000 -10\n\
         1 0 Car 0 0 -1.5 100 150 200 250 1.5 1.6 4.0 2.1 1.7 10.5 0.12\n"
            .to_string(),
    ];
    let mut first_of = Vec::new();
    for ((name, reader), text) in readers.iter().zip(&generated) {
        let dir = family.sample_dir(&format!("generated-{name}"));
        let (rel, reader) = (name.to_string(), *reader);
        first_of.push(family.add(sample(
            format!("generated-{name}"),
            vec![file(name, text.clone().into_bytes(), Layout::TEXT)],
            move |_| reader(&dir.join(&rel)),
        )));
    }
    let real = [
        ("semantic_kitti/sequences/00/calib.txt", 0),
        ("semantic_kitti/sequences/00/poses.txt", 1),
        ("kitti_tracking/training/calib/0001.txt", 2),
        ("kitti_tracking/training/oxts/0001.txt", 3),
        ("kitti_tracking/training/label_02/0001.txt", 4),
    ];
    for (sub, which) in real {
        let Some(path) = common::shared_data(sub) else { continue };
        let (rel, reader) = (readers[which].0.to_string(), readers[which].1);
        let name = folder_name(sub);
        let dir = family.sample_dir(&name);
        family.add(sample(name, vec![file(&rel.clone(), read(&path), Layout::TEXT)], move |_| reader(&dir.join(&rel))));
    }
    for &s in &first_of {
        for (what, bytes) in [
            ("empty".to_string(), Vec::new()),
            ("non-UTF-8".to_string(), b"Tr: 1 0 0 0 \xff 1 0 0 0 0 1 0\n".to_vec()),
            (
                "NaN everywhere".to_string(),
                format!(
                    "Tr: {}\nR_rect {}\nTr_velo_cam {}\nTr_imu_velo {}\n",
                    ["NaN"; 12].join(" "),
                    ["NaN"; 9].join(" "),
                    ["inf"; 12].join(" "),
                    ["-inf"; 12].join(" ")
                )
                .into_bytes(),
            ),
            ("a 1 MB line".to_string(), vec![b'1'; 1 << 20]),
            (
                "huge frame number".to_string(),
                b"99999999999999999999999 0 Car 0 0 -1.5 100 150 200 250 1.5 1.6 4.0 2.0 1.7 10.0 0.1\n".to_vec(),
            ),
        ] {
            family.fixed(s, what, bytes);
        }
    }
    run(family);
}

// ---------------------------------------------------------------------------------------------
// Point files: PLY, LAS/LAZ, text

fn point_file_read(path: &Path, options: &pccn::io::ReadOptions) -> Result<(), Bad> {
    let table = pccn::io::read_point_file(path, options).map_err(refused)?;
    let n = table.len();
    for name in table.names() {
        if table.column(name).map(<[f32]>::len) != Some(n) {
            return Err(wrong(format!("column `{name}` is not {n} long")));
        }
    }
    if table.has("x") && table.has("y") && table.has("z") {
        let positions = table.positions().map_err(refused)?;
        if positions.len() != 3 * n {
            return Err(wrong("positions do not match the point count"));
        }
    }
    if let Some(colours) = table.colours()
        && colours.len() != 3 * n
    {
        return Err(wrong("colours do not match the point count"));
    }
    Ok(())
}

fn point_sample(family: &mut Family, name: &str, rel: &str, bytes: Vec<u8>, layout: Layout, options: pccn::io::ReadOptions) -> usize {
    let dir = family.sample_dir(name);
    let rel_owned = rel.to_string();
    family.add(sample(name, vec![file(rel, bytes, layout)], move |_| point_file_read(&dir.join(&rel_owned), &options)))
}

fn ply_layout(bytes: &[u8]) -> Layout {
    let end = bytes.windows(11).position(|w| w == b"end_header\n").map_or(bytes.len(), |p| p + 11);
    let ascii = bytes.windows(12).any(|w| w == b"format ascii");
    Layout { text: ascii, header_end: Some(end), records: (!ascii).then_some((end, 4)) }
}

#[test]
fn ply_files() {
    let mut family = Family::new("ply");
    let opts = pccn::io::ReadOptions::default;
    let head = |format: &str, count: &str| {
        format!(
            "ply\nformat {format} 1.0\ncomment generated\nelement vertex {count}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        )
    };
    let mut binary = head("binary_little_endian", "3").into_bytes();
    for i in 0..3 {
        binary.extend(f32_bytes(&[i as f32, 1.0, -2.5]));
        binary.extend([255, 0, 51]);
    }
    binary.extend([3, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
    let ascii = format!("{}0 1 -2.5 255 0 51\n1 1 -2.5 0 255 0\n2 1 -2.5 0 0 255\n3 0 1 2\n", head("ascii", "3")).into_bytes();
    let mut big = b"ply\nformat binary_big_endian 1.0\nelement face 1\nproperty list uint int vertex_indices\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nproperty list uchar float uv\nend_header\n".to_vec();
    big.extend(3u32.to_be_bytes());
    (0..3i32).for_each(|i| big.extend(i.to_be_bytes()));
    for p in [[1.5f64, -2.0, 3.25], [4.0, 5.0, 6.0]] {
        p.iter().for_each(|v| big.extend(v.to_be_bytes()));
        big.push(2);
        big.extend(0.5f32.to_be_bytes());
        big.extend(0.25f32.to_be_bytes());
    }
    let b = point_sample(&mut family, "binary-le", "cloud.ply", binary.clone(), ply_layout(&binary), opts());
    let a = point_sample(&mut family, "ascii", "cloud.ply", ascii.clone(), ply_layout(&ascii), opts());
    point_sample(&mut family, "binary-be-lists", "cloud.ply", big.clone(), ply_layout(&big), opts());
    if let Some(root) = common::shared_data("ply") {
        for path in files_under(&root, ".ply") {
            let name = folder_name(&path.strip_prefix(&root).unwrap().to_string_lossy());
            let bytes = read(&path);
            let layout = ply_layout(&bytes);
            point_sample(&mut family, &name, "cloud.ply", bytes, layout, opts());
        }
    }
    for count in ["999999999999", "4000000000", "18446744073709551615", "18446744073709551616", "-1", "x", "1e3"] {
        let mut bytes = head("binary_little_endian", count).into_bytes();
        bytes.extend(&binary[head("binary_little_endian", "3").len()..]);
        family.fixed(b, format!("element vertex {count}"), bytes);
        let mut bytes = head("ascii", count).into_bytes();
        bytes.extend(&ascii[head("ascii", "3").len()..]);
        family.fixed(a, format!("element vertex {count}"), bytes);
    }
    let mut huge_list = binary.clone();
    let at = huge_list.len() - 13;
    huge_list[at] = 0xff;
    family.fixed(b, "face list of 255 ints in 12 bytes", huge_list);
    let mut uint_list = b"ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list uint int v\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    uint_list.extend(u32::MAX.to_le_bytes());
    uint_list.extend([0; 12]);
    family.fixed(b, "face list of u32::MAX ints", uint_list);
    family.fixed(b, "header only", head("binary_little_endian", "3"));
    family.fixed(a, "NaN and infinity", format!("{}nan inf -inf 0 0 0\n1e39 1 1 0 0 0\n2 2 2 0 0 0\n3 0 1 2\n", head("ascii", "3")));
    family.fixed(
        a,
        "non-UTF-8 property name",
        [b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float \xff\xfe\nend_header\n1\n".as_slice()].concat(),
    );
    run(family);
}

/// Where a LAS file's point records start and how long each is.
fn las_layout(bytes: &[u8]) -> Layout {
    let start = u32::from_le_bytes(bytes[96..100].try_into().unwrap()) as usize;
    let record = u16::from_le_bytes(bytes[105..107].try_into().unwrap()) as usize;
    Layout { text: false, header_end: Some(start.min(bytes.len())), records: Some((start, record.max(1))) }
}

#[test]
fn las_laz_files() {
    let mut family = Family::new("las");
    let Some(root) = common::shared_data("las") else { return };
    let mut samples = Vec::new();
    for name in ["simple.las", "simple.laz", "simple1_4.las", "extrabytes.las", "vegetation_1_3.las"] {
        let path = root.join(name);
        if !path.is_file() {
            continue;
        }
        let bytes = read(&path);
        let layout = las_layout(&bytes);
        samples.push((point_sample(&mut family, name, name, bytes.clone(), layout, Default::default()), bytes));
    }
    // Header fields (offset, width) that size or place something: header size, offset to the
    // points, VLR count, point format, record length, point counts, the first VLR's length,
    // the extended VLRs' start and count, the 64-bit point count.
    let fields = [(94, 2), (96, 4), (100, 4), (104, 1), (105, 2), (107, 4), (235, 8), (243, 4), (247, 8)];
    for (s, bytes) in samples.iter().take(3) {
        let header_size = u16::from_le_bytes([bytes[94], bytes[95]]) as usize;
        for (at, width) in fields {
            for value in [0u64, 1, 0x7fff_ffff, u64::MAX, 1 << 40] {
                if at + width > bytes.len() {
                    continue;
                }
                let mut damaged = bytes.clone();
                damaged[at..at + width].copy_from_slice(&value.to_le_bytes()[..width]);
                family.fixed(*s, format!("{width}-byte field at {at} := {value:#x}"), damaged);
            }
        }
        // The first VLR's record length (u16 at 20 past the header).
        for value in [0u16, u16::MAX] {
            let mut damaged = bytes.clone();
            let at = header_size + 20;
            if at + 2 <= damaged.len() {
                damaged[at..at + 2].copy_from_slice(&value.to_le_bytes());
                family.fixed(*s, format!("first VLR length := {value}"), damaged);
            }
        }
    }
    run(family);
}

#[test]
fn text_point_files() {
    let mut family = Family::new("text");
    let opts = pccn::io::ReadOptions::default;
    let xyz = b"# a comment\n// another\n1 2 3 0.5\n\n  4\t5 6 0.25  \n7 8 9 1\n".to_vec();
    let csv = b"X, Y, Z, R, G, B, scalar_Label\r\n1, 2, 3, 255, 0, 51, 4\r\n\r\n\"4\",5,6,0,255,0,1\r\n".to_vec();
    let pts = b"2\n1 2 3\n4 5 6\n1\n7 8 9\n".to_vec();
    let named = b"1 2 3 4 5\n6 7 8 9 10\n".to_vec();
    let x = point_sample(&mut family, "xyz", "cloud.xyz", xyz, Layout::TEXT, opts());
    point_sample(&mut family, "csv", "cloud.csv", csv.clone(), Layout::text_header(after_lines(&csv, 1)), opts());
    let p = point_sample(&mut family, "pts", "cloud.pts", pts, Layout::text_header(2), opts());
    let columns = Some(["x", "y", "z", "reflectance", "class"].map(String::from).to_vec());
    point_sample(&mut family, "named-columns", "cloud.txt", named, Layout::TEXT, pccn::io::ReadOptions { columns, format: None });
    if let Some(path) = common::shared_data("s3dis/Area_5/conferenceRoom_1/Annotations/clutter_1.txt") {
        point_sample(&mut family, "s3dis-clutter", "clutter_1.txt", read(&path), Layout::TEXT, opts());
    }
    for (what, bytes) in [
        ("a 1 MB line", vec![b'5'; 1 << 20]),
        ("1e309", b"1e309 0 0\n0 1e-400 0\n".to_vec()),
        ("NaN and infinity", b"nan inf -inf\n".to_vec()),
        ("header only", b"x y z\n".to_vec()),
        ("commas only", b",,,\n,,,\n".to_vec()),
        ("NUL bytes", vec![0u8; 1000]),
        ("non-UTF-8 header", b"x \xff z\n1 2 3\n".to_vec()),
    ] {
        family.fixed(x, what, bytes);
    }
    family.fixed(p, "count 99999999999999999999", b"99999999999999999999\n1 2 3\n".to_vec());
    family.fixed(p, "count -1", b"-1\n1 2 3\n".to_vec());
    run(family);
}

// ---------------------------------------------------------------------------------------------
// Experiment files

#[test]
fn ron_experiments() {
    let mut family = Family::new("ron");
    let configs = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut first = None;
    for path in files_under(&configs, ".ron") {
        let name = folder_name(&path.strip_prefix(&configs).unwrap().to_string_lossy());
        let dir = family.sample_dir(&name);
        let s = family.add(sample(name, vec![file("experiment.ron", read(&path), Layout::TEXT)], move |_| {
            pccn::experiment::Experiment::load(&dir.join("experiment.ron"), &Default::default()).map(|_| ()).map_err(refused)
        }));
        first.get_or_insert(s);
    }
    let s = first.expect("configs/ holds experiment files");
    for (what, text) in [
        ("empty", String::new()),
        ("deep nesting", "(".repeat(100_000)),
        ("deep lists", format!("Experiment(name: {})", "[".repeat(100_000))),
        ("a huge number", "Experiment(name: \"a\", training: (epochs: 99999999999999999999999999))".into()),
        ("an unterminated string", "Experiment(name: \"a".into()),
        ("an unterminated comment", "/* Experiment(".into()),
        ("NaN learning rate", "Experiment(name: \"a\", training: (learning_rate: NaN))".into()),
        ("20,000 nested Some((", format!("Experiment(name: \"a\", x: {})", "Some((".repeat(20_000))),
        ("20,000 closed Some((", format!("Experiment(name: \"a\", x: {}{})", "Some((".repeat(20_000), "))".repeat(20_000))),
        (
            "an invalid name after 100,000 `name:` in a comment",
            format!(
                "/* {} */ Experiment(name: \"\", model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8]))",
                "name: ".repeat(100_000)
            ),
        ),
    ] {
        family.fixed(s, what, text);
    }
    family.fixed(s, "non-UTF-8", b"Experiment(name: \"\xff\")".to_vec());
    // A name that fails validation, located past 200,000 `name` on one comment line.
    let valid = String::from_utf8(family.samples[s].files[0].bytes.clone()).unwrap();
    let text = format!("// {}\n{}", "name ".repeat(200_000), valid.replacen("name: \"", "name: \"a/", 1));
    family.fixed(s, "an invalid name after 200,000 `name` on a comment line", text);
    run(family);
}

// ---------------------------------------------------------------------------------------------
// Checkpoints: state.json, best.json, burnpack model and optimizer files

/// A burnpack file's header end (10 bytes, then the CBOR metadata) and its data's start.
fn burnpack_layout(bytes: &[u8]) -> Layout {
    let metadata = u32::from_le_bytes(bytes[6..10].try_into().unwrap()) as usize;
    let end = 10 + metadata;
    Layout { text: false, header_end: Some(end), records: Some((end.div_ceil(256) * 256, 4)) }
}

/// Opens the checkpoint at `target` (a run folder, checkpoint folder or file), builds its network
/// from the experiment saved in it, loads the weights and the optimizer state.
fn checkpoint_read(target: &Path) -> Result<(), Bad> {
    let run = pccn::eval::TrainedRun::open(target, None, &Default::default()).map_err(refused)?;
    let device = pccn::DeviceChoice::FLEX.device();
    run.segmentation_network(&device).map_err(refused)?;
    run.checkpoint.load_optimizer(burn::optim::AdamConfig::new().init()).map_err(refused)?;
    Ok(())
}

#[test]
fn checkpoint_folders() {
    let mut family = Family::new("checkpoint");
    let setup = common::temp_dir("hostile-checkpoint-setup");
    let config = common::tiny_experiment(&setup, 1, 0.01);
    let experiment = pccn::experiment::Experiment::load(&config, &Default::default()).unwrap();
    pccn::train::train(&experiment, &pccn::train::TrainOptions { quiet: true, ..Default::default() }).unwrap();
    let run_dir = setup.join("run");
    let checkpoint = pccn::checkpoint::CheckpointStore::new(&run_dir).latest().unwrap().unwrap();
    let checkpoint_rel = format!("checkpoints/{}", checkpoint.file_name().unwrap().to_string_lossy());
    let mut files = Vec::new();
    for rel in ["best.json", "experiment.ron", "metrics.jsonl"] {
        if run_dir.join(rel).is_file() {
            files.push(file(rel, read(&run_dir.join(rel)), Layout::TEXT));
        }
    }
    for name in ["model.bpk", "optimizer.bpk", "state.json"] {
        let bytes = read(&checkpoint.join(name));
        let layout = if name.ends_with(".bpk") { burnpack_layout(&bytes) } else { Layout::TEXT };
        files.push(file(&format!("{checkpoint_rel}/{name}"), bytes, layout));
    }
    let copy = |files: &[SampleFile]| -> Vec<SampleFile> {
        files
            .iter()
            .map(|f| SampleFile { rel: f.rel.clone(), bytes: f.bytes.clone(), layout: f.layout, damageable: f.damageable })
            .collect()
    };
    let dir = family.sample_dir("run-folder");
    let by_run = family.add(sample("run-folder", copy(&files), move |_| checkpoint_read(&dir)));
    let dir = family.sample_dir("checkpoint-folder");
    let rel = checkpoint_rel.clone();
    let by_checkpoint = family.add(sample("checkpoint-folder", copy(&files), move |_| checkpoint_read(&dir.join(&rel))));
    let dir = family.sample_dir("model-file");
    let rel = checkpoint_rel.clone();
    family.add(sample("model-file", copy(&files), move |_| checkpoint_read(&dir.join(&rel).join("model.bpk"))));
    let index = |rel: &str| files.iter().position(|f| f.rel.ends_with(rel)).unwrap();
    let (model, optimizer, state) = (index("model.bpk"), index("optimizer.bpk"), index("state.json"));
    for (file_index, sample_index) in [(model, by_checkpoint), (optimizer, by_checkpoint)] {
        let original = &files[file_index].bytes;
        for (what, bytes) in [
            ("metadata size u32::MAX", {
                let mut b = original.clone();
                b[6..10].copy_from_slice(&u32::MAX.to_le_bytes());
                b
            }),
            ("metadata size 0", {
                let mut b = original.clone();
                b[6..10].copy_from_slice(&0u32.to_le_bytes());
                b
            }),
            ("metadata size 100 MiB", {
                let mut b = original.clone();
                b[6..10].copy_from_slice(&(100u32 << 20).to_le_bytes());
                b
            }),
            ("header only", original[..10].to_vec()),
            ("empty", Vec::new()),
        ] {
            family.fixed.push(Fixed { sample: sample_index, file: file_index, what: what.into(), bytes });
        }
    }
    let state_text = String::from_utf8(files[state].bytes.clone()).unwrap();
    for (what, text) in [
        ("epoch u64::MAX", state_text.replacen("\"epoch\": 1", "\"epoch\": 18446744073709551615", 1)),
        ("epoch 2^64", state_text.replacen("\"epoch\": 1", "\"epoch\": 18446744073709551616", 1)),
        ("epoch -1", state_text.replacen("\"epoch\": 1", "\"epoch\": -1", 1)),
        ("deep nesting", "[".repeat(100_000)),
        ("experiment not RON", state_text.replacen("\"experiment\": \"", "\"experiment\": \"((((", 1)),
    ] {
        family.fixed.push(Fixed { sample: by_checkpoint, file: state, what: what.into(), bytes: text.into_bytes() });
    }
    if let Some(best) = files.iter().position(|f| f.rel == "best.json") {
        family.fixed.push(Fixed {
            sample: by_run,
            file: best,
            what: "best names ../../etc".into(),
            bytes: br#"{"checkpoint": "../../../etc", "metric": "val_miou", "value": 1.0, "epoch": 1}"#.to_vec(),
        });
    }
    run(family);
    std::fs::remove_dir_all(&setup).ok();
}
