//! A mutation fuzzer for the loaders that read a user's bytes: the scenario loader, the URDF
//! loader (with its meshes), the mesh readers (STL, OBJ, DAE) and the PLY reader. It runs
//! offline on the stable toolchain (cargo fuzz needs nightly's sanitizers), seeded with the
//! bundled files and tests/bad/, and mutates them: bit flips, byte and token replacements,
//! numbers swapped for extreme ones (NaN, 1e308, -1, 4294967296), chunks repeated, spliced or
//! cut. A crash is a panic, an abort, an input that takes longer than the watchdog allows, or
//! (run it under `ulimit -v`) an allocation the limit refuses. The input being run is always in
//! `<out>/current.<ext>`; a panic's input is copied to `<out>/crash-<n>.<ext>`.
//!
//! ```sh
//! cargo run --release --example fuzz -- scenario 600       # 10 minutes on the scenario loader
//! ulimit -v 4000000; cargo run --release --example fuzz -- urdf 600 /tmp/fuzz-urdf
//! ```
//! Targets: scenario, urdf, mesh, ply. Exit 0: no crash; 1: crashes (listed).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A small, fast PRNG (xorshift64*), seeded from the target name: runs are repeatable.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const EXTREMES: &[&str] = &[
    ".nan",
    "nan",
    "NaN",
    ".inf",
    "-.inf",
    "1e308",
    "-1e308",
    "1e-308",
    "0",
    "-0",
    "-1",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "100000000",
    "1e20",
    "-2147483649",
    "0x7fffffff",
    "\"\"",
    "[]",
    "{}",
    "~",
    "null",
    "&a",
    "*a",
    "!!binary",
    "..",
    "/",
    "\u{0}",
];

const TOKENS: &[&[u8]] = &[
    b"<link name=\"x\">",
    b"</link>",
    b"<joint name=\"j\" type=\"revolute\">",
    b"</joint>",
    b"<mimic joint=\"j\" multiplier=\"1e308\"/>",
    b"<!--",
    b"-->",
    b"<![CDATA[",
    b"]]>",
    b"<?xml",
    b"element face 4294967295\n",
    b"property list uchar int vertex_indices\n",
    b"end_header\n",
    b"format binary_little_endian 1.0\n",
    b"solid x\n",
    b"facet normal 0 0 0\n",
    b"vertex 1e308 0 0\n",
    b"endsolid\n",
    b"f 1 2 3\n",
    b"f -1 -2 -3\n",
    b"v nan 0 0\n",
    b"mtllib ../../../../etc/passwd\n",
    b"- ",
    b": ",
    b"\n  ",
    b"{",
    b"}",
    b"[",
    b"]",
];

fn mutate(rng: &mut Rng, seeds: &[Vec<u8>], input: &mut Vec<u8>) {
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        let len = input.len().max(1);
        match rng.below(9) {
            0 if !input.is_empty() => {
                let i = rng.below(input.len());
                input[i] ^= 1 << rng.below(8);
            }
            1 if !input.is_empty() => {
                let i = rng.below(input.len());
                input[i] = rng.next() as u8;
            }
            2 => {
                // Replace a number with an extreme one.
                let text = String::from_utf8_lossy(input).into_owned();
                let starts: Vec<usize> = text
                    .char_indices()
                    .filter(|(i, c)| {
                        c.is_ascii_digit()
                            && (*i == 0 || !text.as_bytes()[i - 1].is_ascii_alphanumeric())
                    })
                    .map(|(i, _)| i)
                    .collect();
                if let Some(&s) = starts.get(rng.below(starts.len())) {
                    let e = text[s..]
                        .find(|c: char| !(c.is_ascii_digit() || ".eE-+".contains(c)))
                        .map_or(text.len(), |e| s + e);
                    let with = EXTREMES[rng.below(EXTREMES.len())];
                    *input = [
                        &text.as_bytes()[..s],
                        with.as_bytes(),
                        &text.as_bytes()[e..],
                    ]
                    .concat();
                }
            }
            3 => {
                let at = rng.below(len);
                let t = TOKENS[rng.below(TOKENS.len())];
                let at = at.min(input.len());
                input.splice(at..at, t.iter().copied());
            }
            4 if input.len() > 2 => {
                // Repeat a chunk many times (deep nesting, long lists).
                let a = rng.below(input.len());
                let b = (a + 1 + rng.below(64)).min(input.len());
                let chunk = input[a..b].to_vec();
                let times = 1 + rng.below(2000);
                let mut rep = Vec::with_capacity(chunk.len() * times);
                for _ in 0..times {
                    rep.extend_from_slice(&chunk);
                }
                input.splice(b..b, rep);
            }
            5 if input.len() > 1 => {
                // Cut a range (truncation included).
                let a = rng.below(input.len());
                let b = (a + rng.below(input.len() - a + 1)).min(input.len());
                input.drain(a..b);
            }
            6 => {
                // Splice in part of another seed.
                let other = &seeds[rng.below(seeds.len())];
                if !other.is_empty() {
                    let a = rng.below(other.len());
                    let b = (a + rng.below(256)).min(other.len());
                    let at = rng.below(len).min(input.len());
                    input.splice(at..at, other[a..b].iter().copied());
                }
            }
            7 if input.len() > 4 => {
                // Overwrite 4 bytes with an extreme little-endian integer (binary headers).
                let at = rng.below(input.len() - 4);
                let v: u32 = [0, 1, u32::MAX, 0x8000_0000, 0x7fff_ffff][rng.below(5)];
                input[at..at + 4].copy_from_slice(&v.to_le_bytes());
            }
            _ => {
                let i = rng.below(len).min(input.len());
                input.insert(i, b"\n\t -:{}[]<>/\"'#&*!|>%@`\\"[rng.below(24)]);
            }
        }
    }
    input.truncate(4 << 20);
}

fn read_seeds(paths: &[PathBuf]) -> Vec<Vec<u8>> {
    paths
        .iter()
        .filter_map(|p| std::fs::read(p).ok())
        .filter(|b| b.len() < (4 << 20))
        .collect()
}

fn files_with(dir: &Path, exts: &[&str]) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_with(&p, exts));
        } else if p
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| exts.contains(&e.to_ascii_lowercase().as_str()))
        {
            out.push(p);
        }
    }
    out.sort();
    out
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let target = args
        .first()
        .map(String::as_str)
        .unwrap_or("scenario")
        .to_string();
    let seconds: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(60);
    let out = PathBuf::from(
        args.get(2)
            .cloned()
            .unwrap_or_else(|| format!("target/fuzz-{target}")),
    );
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("{}: {e}", out.display());
        std::process::exit(2);
    }
    // Inputs that name files (a URDF's meshes, a scenario's robot) resolve against copies of
    // the bundled assets beside the input.
    let work = out.join("work");
    let _ = std::fs::remove_dir_all(&work);
    let copied = copy_dir(&root.join("sim"), &work.join("sim"))
        .and_then(|()| std::fs::create_dir_all(work.join("scenarios")));
    if let Err(e) = copied {
        eprintln!("{}: {e}", work.display());
        std::process::exit(2);
    }
    let (exts, ext): (&[&str], &str) = match target.as_str() {
        "scenario" => (&["yaml"], "yaml"),
        "urdf" => (&["urdf"], "urdf"),
        "mesh" => (&["stl", "obj", "dae"], "stl"),
        "ply" => (&["ply"], "ply"),
        t => {
            eprintln!("unknown target {t:?}: expected scenario, urdf, mesh or ply");
            std::process::exit(2);
        }
    };
    let mut seed_files = files_with(&root.join("scenarios"), exts);
    seed_files.extend(files_with(&root.join("tests/bad"), exts));
    seed_files.extend(files_with(&root.join("sim"), exts));
    let mut seeds = read_seeds(&seed_files);
    if target == "ply" {
        seeds.push(simrig::dataset::pvnet::model_ply(&cube()).into_bytes());
    }
    if seeds.is_empty() {
        eprintln!("no seed files for {target}");
        std::process::exit(2);
    }
    // Inputs live where the seeds' relative paths resolve: scenarios in work/scenarios (they
    // name ../sim/...), URDFs beside the bundled arm's meshes.
    let input_dir = match target.as_str() {
        "scenario" => work.join("scenarios"),
        "urdf" => work.join("sim/robots/simrig_arm"),
        _ => work.clone(),
    };
    let current = input_dir.join(format!("current.{ext}"));
    let exec_started = Arc::new(AtomicU64::new(0));
    let t0 = Instant::now();
    {
        // Watchdog: an input that runs for more than 20 s is a hang.
        let started = exec_started.clone();
        let current = current.clone();
        let out = out.clone();
        std::thread::spawn(move || {
            loop {
                std::thread::sleep(Duration::from_millis(500));
                let s = started.load(Ordering::Relaxed);
                if s > 0 && (t0.elapsed().as_millis() as u64).saturating_sub(s) > 20_000 {
                    let _ = std::fs::copy(&current, out.join(format!("hang.{}", "bin")));
                    eprintln!(
                        "HANG: the input in {}/hang.bin ran for over 20 s",
                        out.display()
                    );
                    std::process::exit(1);
                }
            }
        });
    }
    std::panic::set_hook(Box::new(|_| {}));
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ (target.len() as u64 * 0x1000_0001));
    let (mut execs, mut crashes, mut errors) = (0u64, 0u64, 0u64);
    let mut input = Vec::new();
    let deadline = Duration::from_secs(seconds);
    let mut last_report = Instant::now();
    while t0.elapsed() < deadline {
        input.clone_from(&seeds[rng.below(seeds.len())]);
        mutate(&mut rng, &seeds, &mut input);
        if std::fs::write(&current, &input).is_err() {
            eprintln!("cannot write {}", current.display());
            std::process::exit(2);
        }
        let current_ext = if target == "mesh" {
            // Try the mutated bytes as each mesh format in turn.
            ["stl", "obj", "dae"][rng.below(3)]
        } else {
            ext
        };
        let path = current.with_extension(current_ext);
        if current_ext != ext {
            let _ = std::fs::write(&path, &input);
        }
        exec_started.store(t0.elapsed().as_millis() as u64 + 1, Ordering::Relaxed);
        let r = std::panic::catch_unwind(|| run_one(&target, &path));
        exec_started.store(0, Ordering::Relaxed);
        execs += 1;
        match r {
            Ok(true) => {}
            Ok(false) => errors += 1,
            Err(p) => {
                crashes += 1;
                let msg = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                let keep = out.join(format!("crash-{crashes}.{current_ext}"));
                let _ = std::fs::write(&keep, &input);
                eprintln!("CRASH {}: {msg}", keep.display());
            }
        }
        if last_report.elapsed() > Duration::from_secs(30) {
            last_report = Instant::now();
            eprintln!(
                "{target}: {execs} inputs in {:.0} s, {errors} rejected with an error, {crashes} crashes",
                t0.elapsed().as_secs_f64()
            );
        }
    }
    println!(
        "{target}: {execs} inputs in {:.0} s ({:.0}/s), {errors} rejected with an error, {crashes} crashes",
        t0.elapsed().as_secs_f64(),
        execs as f64 / t0.elapsed().as_secs_f64()
    );
    std::process::exit(i32::from(crashes > 0));
}

/// Loads one input; true when it was accepted, false when it was refused with an error.
fn run_one(target: &str, path: &Path) -> bool {
    match target {
        "scenario" => simrig::scenario::Scenario::load(path).is_ok(),
        "urdf" => simrig::assets::RobotModel::load(path).is_ok(),
        "mesh" => simrig::assets::load_mesh(path).is_ok(),
        _ => simrig::dataset::pvnet::read_ply(path).is_ok(),
    }
}

fn cube() -> simrig::assets::TriMeshData {
    use nalgebra::Point3;
    let v = |x: f64, y: f64, z: f64| Point3::new(x, y, z);
    simrig::assets::TriMeshData {
        vertices: vec![
            v(0.0, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
            v(1.0, 1.0, 0.0),
            v(0.0, 1.0, 0.0),
            v(0.0, 0.0, 1.0),
            v(1.0, 0.0, 1.0),
            v(1.0, 1.0, 1.0),
            v(0.0, 1.0, 1.0),
        ],
        triangles: vec![
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ],
    }
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()))?;
        } else {
            std::fs::copy(&p, to.join(e.file_name()))?;
        }
    }
    Ok(())
}
