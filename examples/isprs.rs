//! The ground filter on the ISPRS 2003 filter-test samples: type I / II /
//! total error per sample (the measures of Sithole & Vosselman 2004) for SMRF
//! (`GroundSection::smrf`) beside the `grid` PMF (the default) and PCL's
//! tutorial PMF, with the filter's time. To score a subset (e.g. the tuning
//! samples), point DIR at a folder of links to those pairs.
//!
//! `cargo run --release --example isprs -- DIR [KEY=VALUE ...]`
//!
//! DIR holds `sampNN-utm.pcd` and `sampNN-utm-ground.pcd` pairs (all 15 are in
//! PointCloudLibrary/data `terrain/`; two are in `../shared/data/ground`).
//! `KEY=VALUE` pairs override fields of `[scene.ground]` for the SMRF column
//! (e.g. `slope=0.2 cut_m=20`), to try settings; `--ours-only` skips the
//! other two columns.
use std::path::{Path, PathBuf};
use std::time::Instant;

use scanplan::mission::GroundSection;
use scanplan::scene::ground::{classification_errors, ground_indices, GroundErrors};
use scanplan::scene::io::{read_cloud, OffsetMode, ReadOptions};

type Cloud = Vec<nalgebra::Point3<f64>>;

fn read_pair(dir: &Path, stem: &str) -> Result<(Cloud, Cloud), Box<dyn std::error::Error>> {
    let all = read_cloud(
        &dir.join(format!("{stem}-utm.pcd")),
        &ReadOptions {
            units_to_m: 1.0,
            offset: OffsetMode::Auto,
        },
    )?;
    let opts = ReadOptions {
        units_to_m: 1.0,
        offset: OffsetMode::Fixed(all.offset_m),
    };
    let gr = read_cloud(&dir.join(format!("{stem}-utm-ground.pcd")), &opts)?;
    Ok((all.positions_m, gr.positions_m))
}

/// Settings from `KEY=VALUE` overrides of the defaults.
fn settings(overrides: &[String]) -> Result<GroundSection, Box<dyn std::error::Error>> {
    let text: String = overrides
        .iter()
        .map(|kv| {
            let (k, v) = kv
                .split_once('=')
                .ok_or(format!("{kv}: expected KEY=VALUE"))?;
            let v = if v.parse::<f64>().is_ok() || v == "true" || v == "false" {
                v.to_string()
            } else {
                format!("\"{v}\"")
            };
            Ok(format!("{k} = {v}\n"))
        })
        .collect::<Result<_, String>>()?;
    // The overrides on top of SMRF's settings.
    let mut table = toml::Table::try_from(GroundSection::smrf())?;
    table.extend(toml::from_str::<toml::Table>(&text)?);
    Ok(table.try_into()?)
}

fn run(all: &Cloud, gr: &Cloud, p: &GroundSection) -> (GroundErrors, f64) {
    let t0 = Instant::now();
    let g = ground_indices(all, p);
    let dt = t0.elapsed().as_secs_f64();
    (classification_errors(all, &g, gr, 0.01), dt)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(args.first().ok_or("usage: isprs DIR [KEY=VALUE ...]")?);
    let ours_only = args.iter().any(|a| a == "--ours-only");
    let kv: Vec<String> = args[1..]
        .iter()
        .filter(|a| *a != "--ours-only")
        .cloned()
        .collect();
    let mut columns = vec![("smrf", settings(&kv)?)];
    if !ours_only {
        columns.push(("grid", GroundSection::grid()));
        columns.push(("pcl", GroundSection::pcl_tutorial()));
    }
    let mut stems: Vec<String> = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter_map(|n| n.strip_suffix("-utm-ground.pcd").map(str::to_string))
        .collect();
    stems.sort();
    if stems.is_empty() {
        return Err(format!("{}: no sampNN-utm-ground.pcd files", dir.display()).into());
    }
    print!("| sample | points |");
    for (name, _) in &columns {
        print!(" {name} I % | {name} II % | {name} total % |");
    }
    println!();
    println!("|---|---:|{}", "---:|".repeat(3 * columns.len()));
    let mut sums = vec![[0.0; 3]; columns.len()];
    let mut times = vec![0.0; columns.len()];
    for stem in &stems {
        let (all, gr) = read_pair(&dir, stem)?;
        print!("| {stem} | {} |", all.len());
        for (c, (_, p)) in columns.iter().enumerate() {
            let (e, dt) = run(&all, &gr, p);
            print!(
                " {:.2} | {:.2} | {:.2} |",
                e.type_i_pct, e.type_ii_pct, e.total_pct
            );
            for (s, v) in sums[c]
                .iter_mut()
                .zip([e.type_i_pct, e.type_ii_pct, e.total_pct])
            {
                *s += v;
            }
            times[c] += dt;
        }
        println!();
    }
    let n = stems.len() as f64;
    print!("| **mean** ({} samples) | |", stems.len());
    for s in &sums {
        print!(" {:.2} | {:.2} | **{:.2}** |", s[0] / n, s[1] / n, s[2] / n);
    }
    println!();
    print!("\nfilter time over all samples:");
    for ((name, _), t) in columns.iter().zip(&times) {
        print!(" {name} {t:.2} s;");
    }
    println!();
    Ok(())
}
