//! Shared plumbing of the amb examples: command-line options, progress bars,
//! `metrics.json`, and image output. Each example takes `--out DIR` and
//! `--seed N`, writes its results under DIR, writes `DIR/metrics.json` and
//! prints the same JSON object as its last line of stdout (DESIGN.md).

pub mod hand;
pub mod score;
pub mod timed;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use amb_hw::DepthImage;
use amb_hw::image::{Rgb, RgbImage};

/// The rig named by `--rig FILE` (with the folder its paths are relative
/// to), or the built-in one (relative to the working directory), with its
/// noise seeded by `seed`.
///
/// # Errors
/// The rig file's [`amb_sim::SimError`].
pub fn rig_from_args(args: &Args, seed: u64) -> Result<(amb_sim::Rig, PathBuf), amb_sim::SimError> {
    let (mut rig, dir) = match args.path("rig") {
        Some(p) => amb_sim::Rig::from_file(&p)?,
        None => (amb_sim::Rig::default_rig(), PathBuf::from(".")),
    };
    rig.noise.seed = seed;
    Ok((rig, dir))
}

/// The Chapter 4 self-model: loaded from `--model DIR` (its `model.json`
/// and hand reference, saved by an earlier run), or built now by
/// `amb_kinid::bootstrap` on `robot` and saved under `out` for the next run.
///
/// # Errors
/// File, parse and bootstrap errors.
pub fn model_from_args_or_bootstrap<R: amb_hw::Actuators + amb_hw::DepthCamera + ?Sized>(
    args: &Args,
    robot: &mut R,
    out: &Path,
) -> Result<
    (
        amb_kinid::KinematicModel,
        amb_homing::measure::HandReference,
    ),
    Box<dyn std::error::Error>,
> {
    use amb_homing::measure::HandReference;
    match args.path("model") {
        Some(from) => {
            let model = amb_kinid::KinematicModel::from_json(&std::fs::read_to_string(
                from.join("model.json"),
            )?)?;
            Ok((model, HandReference::load(&from)?))
        }
        None => {
            let t = std::time::Instant::now();
            let boot =
                amb_kinid::bootstrap(robot, &amb_kinid::BootstrapConfig::default(), &mut |_| {})?;
            eprintln!("bootstrap {:.1} s", t.elapsed().as_secs_f64());
            let hand = HandReference::from_bootstrap(&boot);
            std::fs::write(out.join("model.json"), boot.model.to_json()?)?;
            hand.save(out)?;
            Ok((boot.model, hand))
        }
    }
}

/// Parsed `--key value` options and `--flag` switches.
#[derive(Debug, Clone)]
pub struct Args {
    values: BTreeMap<String, String>,
    flags: Vec<String>,
    program: String,
}

impl Args {
    /// Parses `std::env::args`, accepting only the keys in `allowed`; exits
    /// with a usage message on anything else.
    pub fn parse(allowed: &[(&str, &str)]) -> Self {
        Self::parse_with_flags(allowed, &[])
    }

    /// [`Args::parse`], also accepting the value-less switches in `flags`.
    pub fn parse_with_flags(allowed: &[(&str, &str)], flags: &[(&str, &str)]) -> Self {
        let mut it = std::env::args();
        let program = it.next().unwrap_or_default();
        let mut values = BTreeMap::new();
        let mut set = Vec::new();
        let usage = || {
            let mut s = format!("usage: {program}");
            for (k, help) in allowed {
                s.push_str(&format!("\n  --{k} <value>   {help}"));
            }
            for (k, help) in flags {
                s.push_str(&format!("\n  --{k}   {help}"));
            }
            s
        };
        let rest: Vec<String> = it.collect();
        let mut i = 0;
        while i < rest.len() {
            let a = &rest[i];
            if a == "--help" || a == "-h" {
                println!("{}", usage());
                std::process::exit(0);
            }
            let Some(key) = a.strip_prefix("--") else {
                eprintln!("unexpected argument {a:?}\n{}", usage());
                std::process::exit(2);
            };
            if flags.iter().any(|(k, _)| *k == key) {
                set.push(key.to_owned());
                i += 1;
                continue;
            }
            if !allowed.iter().any(|(k, _)| *k == key) {
                eprintln!("unknown option --{key}\n{}", usage());
                std::process::exit(2);
            }
            let Some(v) = rest.get(i + 1) else {
                eprintln!("option --{key} needs a value\n{}", usage());
                std::process::exit(2);
            };
            values.insert(key.to_owned(), v.clone());
            i += 2;
        }
        Self {
            values,
            flags: set,
            program,
        }
    }

    /// Whether the switch `--key` was given.
    pub fn flag(&self, key: &str) -> bool {
        self.flags.iter().any(|f| f == key)
    }

    /// The value of `--key` parsed as `T`, or `default`; exits on a bad value.
    pub fn get<T: std::str::FromStr>(&self, key: &str, default: T) -> T {
        match self.values.get(key) {
            None => default,
            Some(v) => v.parse().unwrap_or_else(|_| {
                eprintln!("{}: bad value {v:?} for --{key}", self.program);
                std::process::exit(2);
            }),
        }
    }

    /// The value of `--key` as a path, if given.
    pub fn path(&self, key: &str) -> Option<PathBuf> {
        self.values.get(key).map(PathBuf::from)
    }
}

/// A progress bar on stderr for `len` steps of `what`.
pub fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(len),
        indicatif::ProgressDrawTarget::stderr(),
    );
    let style =
        indicatif::ProgressStyle::with_template("{msg:>14} [{bar:40}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> ");
    bar.set_style(style);
    bar.set_message(what.to_owned());
    bar
}

/// Writes `DIR/metrics.json` and prints the same object as the last line of
/// stdout.
pub fn write_metrics(out: &Path, metrics: &serde_json::Value) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    let text = serde_json::to_string(metrics)?;
    std::fs::write(out.join("metrics.json"), format!("{text}\n"))?;
    println!("{text}");
    Ok(())
}

/// The median of `values` (NaN-free), or NaN when empty.
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// False-colour rendering of a depth image: near = red through yellow,
/// green, cyan to far = blue over `[near, far]` metres; invalid pixels black.
pub fn depth_to_rgb(depth: &DepthImage, near: f32, far: f32) -> RgbImage {
    RgbImage::from_fn(depth.width(), depth.height(), |u, v| {
        match depth.get(u, v) {
            None => Rgb([0, 0, 0]),
            Some(z) => {
                let t = ((z - near) / (far - near)).clamp(0.0, 1.0);
                // Piecewise-linear hue ramp red (0) -> blue (1).
                let h = t * 4.0;
                let (r, g, b) = match h as u32 {
                    0 => (1.0, h, 0.0),
                    1 => (2.0 - h, 1.0, 0.0),
                    2 => (0.0, 1.0, h - 2.0),
                    _ => (0.0, (4.0 - h).max(0.0), 1.0),
                };
                Rgb([(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8])
            }
        }
    })
}
