//! The seeded random layouts of the built-in generator (`scene.layout = "random"`).

use std::collections::BTreeSet;

use nalgebra::Point3;
use scanplan::mission::{Mission, MissionError, SceneSection, SyntheticLayout};
use scanplan::scene::pipeline::{load_cloud, process};
use scanplan::scene::synthetic::{
    generate, generate_random, random_layout, SyntheticLabel, TargetKind,
};

/// FNV-1a over the bits of every coordinate.
fn fingerprint(points: &[Point3<f64>]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in points {
        for v in [p.x, p.y, p.z] {
            for b in v.to_bits().to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x100_0000_01b3);
            }
        }
    }
    h
}

#[test]
fn builtin_scene_is_unchanged_by_the_layout_generator() {
    // Pinned: the built-in mission, its tests and the README's figures
    // depend on these very points, so a change to them must be deliberate.
    let s = generate(7);
    assert!(s.layout.is_none());
    assert_eq!(s.cloud.len(), 154_437);
    assert_eq!(
        format!("{:#018x}", fingerprint(&s.cloud.positions_m)),
        "0x2d034f54d1620777"
    );
}

#[test]
fn random_layouts_are_deterministic_per_seed() {
    assert_eq!(random_layout(3), random_layout(3));
    assert_ne!(random_layout(3), random_layout(4));
    let a = generate_random(3);
    let b = generate_random(3);
    assert_eq!(a.cloud, b.cloud);
    assert_eq!(a.labels, b.labels);
    assert_eq!(a.layout, Some(random_layout(3)));
    let c = generate_random(4);
    assert_ne!(a.cloud.len(), c.cloud.len());
    // Not the built-in scene under another name.
    assert_ne!(generate(3).cloud.len(), a.cloud.len());
}

#[test]
fn random_layouts_show_every_feature_across_30_seeds() {
    let layouts: Vec<_> = (0..30).map(random_layout).collect();
    let features: Vec<_> = layouts.iter().map(|l| l.features()).collect();
    let kinds: BTreeSet<TargetKind> = features.iter().map(|f| f.kind).collect();
    assert_eq!(kinds.len(), 5, "target kinds seen: {kinds:?}");
    let count = |f: &dyn Fn(&scanplan::scene::synthetic::LayoutFeatures) -> bool| {
        features.iter().filter(|x| f(x)).count()
    };
    assert!(count(&|f| f.towers >= 1) >= 10, "towers");
    assert!(count(&|f| f.towers == 2) >= 2, "two towers");
    assert!(count(&|f| f.trees_near_walls >= 1) >= 10, "trees by walls");
    assert!(count(&|f| f.steep_ground) >= 5, "steep ground");
    assert!(count(&|f| !f.steep_ground) >= 5, "gentle ground");
    assert!(count(&|f| f.buildings >= 3) >= 5, "several buildings");
    assert!(count(&|f| f.overhang) >= 5, "eaves");
    for l in &layouts {
        let t = &l.target;
        // Obstacles stand clear of the target; trees by the walls keep 0.7 m.
        for tw in &l.towers {
            let d = t.wall_distance_m(tw.centre_m[0], tw.centre_m[1]);
            assert!(d > tw.radius_m() + 3.0, "seed {}: tower {d} m", l.seed);
        }
        for o in &l.others {
            let gap = o.centre_m[0].hypot(o.centre_m[1]) - o.radius_m() - t.radius_m();
            assert!(gap >= 4.9, "seed {}: building gap {gap} m", l.seed);
        }
        for tr in &l.trees {
            let gap = t.wall_distance_m(tr.centre_m[0], tr.centre_m[1]) - tr.crown_m;
            assert!(gap >= 0.7, "seed {}: tree {gap} m from a wall", l.seed);
        }
    }
}

/// The first seed in 0..30 whose target is `kind`.
fn seed_of(kind: TargetKind) -> u64 {
    (0..30)
        .find(|&s| random_layout(s).kind == kind)
        .expect("every kind within 30 seeds (tested above)")
}

#[test]
fn courtyards_arches_and_bridges_are_open_underneath() {
    // Ground is scanned inside the courtyard, through the arch and under the
    // bridge: the passages exist in the cloud, not only in the layout.
    for kind in [TargetKind::Courtyard, TargetKind::Arch, TargetKind::Bridged] {
        let seed = seed_of(kind);
        let s = generate_random(seed);
        let l = s.layout.as_ref().expect("a random layout");
        let t = &l.target;
        // The open place: the middle of the target's bounding box in its
        // frame (courtyard, arch passage and bridge span all sit there).
        let wings: Vec<_> = t.parts.iter().filter(|b| b.on_ground).collect();
        let centre = match kind {
            TargetKind::Bridged => {
                let deck = t
                    .parts
                    .iter()
                    .find(|b| !b.on_ground && b.max_m[2] - b.min_m[2] == 3.0);
                let d = deck.expect("a footbridge");
                [
                    0.5 * (d.min_m[0] + d.max_m[0]),
                    0.5 * (d.min_m[1] + d.max_m[1]),
                ]
            }
            _ => {
                // The middle of the wings' extent along axis `k`.
                let mid = |k: usize| {
                    let lo = wings
                        .iter()
                        .map(|b| b.min_m[k])
                        .fold(f64::INFINITY, f64::min);
                    let hi = wings
                        .iter()
                        .map(|b| b.max_m[k])
                        .fold(f64::NEG_INFINITY, f64::max);
                    0.5 * (lo + hi)
                };
                [mid(0), mid(1)]
            }
        };
        let (sn, cs) = t.yaw_rad.sin_cos();
        let c = [
            t.centre_m[0] + cs * centre[0] - sn * centre[1],
            t.centre_m[1] + sn * centre[0] + cs * centre[1],
        ];
        let ground_there = s
            .cloud
            .positions_m
            .iter()
            .zip(&s.labels)
            .filter(|(p, &l)| l == SyntheticLabel::Ground && (p.x - c[0]).hypot(p.y - c[1]) < 1.0)
            .count();
        assert!(
            ground_there > 20,
            "{kind:?} seed {seed}: {ground_there} ground points at its middle"
        );
        // And building surface above that ground for the arch and bridge.
        if kind != TargetKind::Courtyard {
            let above = s
                .cloud
                .positions_m
                .iter()
                .zip(&s.labels)
                .filter(|(p, &l)| {
                    l == SyntheticLabel::Building && (p.x - c[0]).hypot(p.y - c[1]) < 1.0
                })
                .count();
            assert!(above > 20, "{kind:?} seed {seed}: nothing overhead");
        }
    }
}

#[test]
fn scene_pipeline_finds_the_target_building_on_every_kind_of_layout() {
    // Default scene settings (what missions/builtin.toml spells out).
    let settings = SceneSection::default();
    for kind in [
        TargetKind::Block,
        TargetKind::LShape,
        TargetKind::Courtyard,
        TargetKind::Arch,
        TargetKind::Bridged,
    ] {
        let seed = seed_of(kind);
        let syn = generate_random(seed);
        let scene = process(format!("seed {seed}"), syn.cloud.clone(), &settings)
            .unwrap_or_else(|e| panic!("{kind:?} seed {seed}: {e}"));
        let index = scanplan::spatial::KdIndex::new(&syn.cloud.positions_m);
        let label_of = |i: usize| syn.labels[index.nearest_k(&scene.cloud.positions_m[i], 1)[0].0];
        let in_target = scene
            .target
            .indices
            .iter()
            .filter(|&&i| label_of(i) == SyntheticLabel::Building)
            .count();
        let building = (0..scene.cloud.len())
            .filter(|&i| label_of(i) == SyntheticLabel::Building)
            .count();
        let purity = in_target as f64 / scene.target.indices.len() as f64;
        let recall = in_target as f64 / building as f64;
        assert!(
            purity > 0.9 && recall > 0.9,
            "{kind:?} seed {seed}: target purity {purity:.3}, recall {recall:.3}"
        );
        // Every tower, other building and tree is outside the target and
        // gets a keep-out.
        assert!(
            scene.keep_outs.len() > 1,
            "{kind:?} seed {seed}: no obstacles"
        );
    }
}

fn mission(text: &str) -> Result<Mission, MissionError> {
    Mission::from_toml_str(text, "m.toml".as_ref(), ".".as_ref())
}

#[test]
fn missions_choose_the_random_layout_and_reject_it_on_a_file() {
    let m = mission("[scene]\nsource = \"builtin\"\nlayout = \"random\"\nseed = 5\n").unwrap();
    assert_eq!(m.scene.layout, SyntheticLayout::Random);
    let (name, cloud) = load_cloud(&m.scene, &m.base_dir).unwrap();
    assert!(name.contains("random") && name.contains('5'), "{name}");
    assert_eq!(cloud, generate_random(5).cloud);
    // The default stays the built-in scene.
    let m = mission("[scene]\nseed = 7\n").unwrap();
    assert_eq!(
        load_cloud(&m.scene, &m.base_dir).unwrap().1,
        generate(7).cloud
    );
    // A layout with a file source is refused, naming the field.
    let e = mission("[scene]\nsource = \"x.laz\"\nlayout = \"random\"\n").unwrap_err();
    match e {
        MissionError::Invalid { field, problem, .. } => {
            assert_eq!(field, "scene.layout");
            assert!(problem.contains("builtin"), "{problem}");
        }
        other => panic!("{other}"),
    }
    // An unknown layout names the key's line and the values expected.
    let e = mission("[scene]\nlayout = \"city\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 2") && e.contains("random"), "{e}");
}
