//! Point-cloud readers and the PLY writer, on the real test data and on small
//! hand-written files (good and bad).

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};
use scanplan::output::OutputError;
use scanplan::scene::io::{
    read_cloud, write_ply, write_ply_colored, CloudReadError, OffsetMode, ReadOptions,
};
use scanplan::scene::PointCloud;

/// A file under `../shared/data` (read-only test data), as a `&'static str`.
macro_rules! data_file {
    ($rel:literal) => {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/", $rel)
    };
}

const BUNNY: &str = data_file!("scenes/bun_zipper.ply");
const LAMPPOST: &str = data_file!("scenes/lamppost.pcd");
const LION: &str = data_file!("scenes/lion_takanawa.copc.laz");
const AUTZEN: &str = data_file!("scenes/autzen_trim.laz");
const SAMP11: &str = data_file!("ground/samp11-utm.pcd");
const SAMP12: &str = data_file!("ground/samp12-utm.pcd");

fn no_offset() -> ReadOptions {
    ReadOptions {
        units_to_m: 1.0,
        offset: OffsetMode::None,
    }
}

fn extent(c: &PointCloud) -> Vector3<f64> {
    let (lo, hi) = c.bounds_m().expect("non-empty cloud");
    hi - lo
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Where a non-finite coordinate was found, (point index, line), if that is
/// the error.
fn non_finite_at(err: &CloudReadError) -> Option<(usize, Option<usize>)> {
    match err {
        CloudReadError::NonFinite {
            point_index, line, ..
        } => Some((*point_index, *line)),
        _ => None,
    }
}

/// Reads `path`, expecting failure, and checks the message names the file.
fn read_err(path: &Path) -> CloudReadError {
    let err = read_cloud(path, &ReadOptions::default()).expect_err("reading should fail");
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    assert!(
        err.to_string().contains(&name),
        "message does not name {name}: {err}"
    );
    err
}

// ---------------------------------------------------------------- real data

#[test]
fn bunny_ply_reads_all_vertices_with_plausible_size() {
    let c = read_cloud(Path::new(BUNNY), &no_offset()).unwrap();
    assert_eq!(c.len(), 35_947);
    assert!(c.colors.is_none() && c.normals.is_none());
    // First vertex of the file, exactly as written in its ascii text (parsed as
    // f64 even though the header says float: never through f32).
    let p0 = c.positions_m[0];
    assert_eq!(p0, Point3::new(-0.0378297, 0.12794, 0.00447467));
    let e = extent(&c);
    assert!(e.x > 0.1 && e.x < 0.2, "bunny width {} m", e.x);
    assert!(e.y > 0.1 && e.y < 0.2, "bunny height {} m", e.y);
    assert!(e.z > 0.08 && e.z < 0.2, "bunny depth {} m", e.z);

    // Auto offset: whole metres, and the cloud shifted by exactly that.
    let auto = read_cloud(Path::new(BUNNY), &ReadOptions::default()).unwrap();
    assert_eq!(auto.offset_m, Vector3::new(0.0, 0.0, -1.0)); // centre rounds to 0, floor(min z) = -1
    assert_eq!(auto.positions_m[0], p0 - auto.offset_m);
}

#[test]
fn lamppost_pcd_ascii_reads_all_points() {
    let c = read_cloud(Path::new(LAMPPOST), &no_offset()).unwrap();
    assert_eq!(c.len(), 1_771);
    assert_eq!(c.positions_m[0], Point3::new(-10.0, 0.0, 0.0));
    assert_eq!(
        c.positions_m[1],
        Point3::new(-10.015625, 0.0, 0.042999268f32 as f64)
    );
    let e = extent(&c);
    assert!(e.z > 1.0 && e.z < 20.0, "lamppost height {} m", e.z);
}

#[test]
fn lion_copc_laz_reads_all_points_with_colours() {
    let c = read_cloud(Path::new(LION), &ReadOptions::default()).unwrap();
    assert_eq!(c.len(), 341_989);
    let colors = c.colors.as_ref().expect("point format 7 has colours");
    assert_eq!(colors.len(), c.len());
    // A photogrammetric scene: many distinct colours, not all black or saturated.
    let mut distinct: Vec<[u8; 3]> = colors.iter().step_by(97).copied().collect();
    distinct.sort_unstable();
    distinct.dedup();
    assert!(
        distinct.len() > 500,
        "only {} distinct colours",
        distinct.len()
    );
    let mean_r = colors.iter().map(|c| c[0] as f64).sum::<f64>() / colors.len() as f64;
    assert!(mean_r > 20.0 && mean_r < 235.0, "mean red {mean_r}");
    // Auto offset puts the lowest point at z in [0, 1) and the centre near 0.
    let (lo, hi) = c.bounds_m().unwrap();
    assert!(lo.z >= 0.0 && lo.z < 1.0, "min z {}", lo.z);
    assert!(((lo.x + hi.x) / 2.0).abs() <= 0.5 && ((lo.y + hi.y) / 2.0).abs() <= 0.5);
    let e = hi - lo;
    assert!(
        e.x > 2.0 && e.x < 200.0 && e.y > 2.0 && e.y < 200.0,
        "extent {e:?}"
    );
}

#[test]
fn autzen_in_feet_is_scaled_to_metres_with_mm_precision() {
    let ft = 0.3048;
    let opts = ReadOptions {
        units_to_m: ft,
        offset: OffsetMode::Auto,
    };
    let c = read_cloud(Path::new(AUTZEN), &opts).unwrap();
    assert_eq!(c.len(), 110_000);
    let e = extent(&c);
    assert!(e.x > 100.0 && e.x < 2000.0, "x extent {} m", e.x);
    assert!(e.y > 100.0 && e.y < 2000.0, "y extent {} m", e.y);
    assert!(e.z > 5.0 && e.z < 300.0, "z extent {} m", e.z);
    // Oregon State Plane coordinates in metres: ~ 1.3e6 m east, 0.3e6 m north.
    assert!(c.offset_m.x.abs() > 1e5, "offset {:?}", c.offset_m);
    assert_eq!(c.offset_m.map(f64::fract), Vector3::zeros());

    // Against the las crate directly: offset + position == raw scaled coordinate.
    let mut reader = las::Reader::from_path(AUTZEN).unwrap();
    let pd = reader.read_all().unwrap();
    let raw: Vec<[f64; 3]> = pd
        .x()
        .zip(pd.y())
        .zip(pd.z())
        .map(|((x, y), z)| [x, y, z])
        .collect();
    for i in [0usize, 1, 4_321, 54_999, 109_999] {
        let got = c.offset_m + c.positions_m[i].coords;
        let want = Vector3::new(raw[i][0] * ft, raw[i][1] * ft, raw[i][2] * ft);
        assert!((got - want).amax() < 1e-3, "point {i}: {got:?} vs {want:?}");
    }
}

#[test]
fn ground_pcds_binary_compressed_utm_are_recentred() {
    for path in [SAMP11, SAMP12] {
        let meta = pcd_rs::PcdMeta::from_path(path).unwrap();
        let c = read_cloud(Path::new(path), &ReadOptions::default()).unwrap();
        assert_eq!(c.len() as u64, meta.num_points, "{path}");
        let (lo, hi) = c.bounds_m().unwrap();
        for p in [lo, hi] {
            assert!(
                p.x.abs() < 1000.0 && p.y.abs() < 1000.0,
                "{path}: {p:?} not recentred"
            );
        }
        assert!(
            c.offset_m.y > 1e6,
            "{path}: UTM northing offset {:?}",
            c.offset_m
        );
    }
}

// ------------------------------------------------------------- round trips

#[test]
fn write_ply_round_trips_positions_colours_normals_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let cloud = PointCloud {
        positions_m: vec![
            Point3::new(0.1, -2.5e-7, 3.0),
            Point3::new(5_123_456.789_123, 412_345.001, -12.25),
            Point3::new(-1.0 / 3.0, 2.0 / 7.0, 1e-300),
        ],
        colors: Some(vec![[0, 128, 255], [1, 2, 3], [255, 255, 0]]),
        normals: Some(vec![
            Vector3::z(),
            Vector3::new(0.6, 0.8, 0.0),
            Vector3::new(-1.0 / 3f64.sqrt(), 1.0 / 3f64.sqrt(), 1.0 / 3f64.sqrt()),
        ]),
        classes: None,
        offset_m: Vector3::new(500_000.0, 5_000_000.0, 10.0),
    };
    let path = dir.path().join("sub/out.PLY");
    write_ply(&path, &cloud).unwrap();
    let text = std::fs::read(&path).unwrap();
    let header = String::from_utf8_lossy(&text[..300]);
    assert!(header.contains("format binary_little_endian 1.0"));
    assert!(header.contains("comment offset_m 500000.0 5000000.0 10.0"));
    let back = read_cloud(&path, &no_offset()).unwrap();
    assert_eq!(back.positions_m, cloud.positions_m);
    assert_eq!(back.colors, cloud.colors);
    assert_eq!(back.normals, cloud.normals);

    // Bare positions: no colour or normal properties at all.
    let bare = PointCloud::from_positions(cloud.positions_m.clone());
    write_ply(&path, &bare).unwrap();
    let back = read_cloud(&path, &no_offset()).unwrap();
    assert_eq!(back, bare);
}

#[test]
fn write_ply_colored_round_trips_and_rejects_mismatched_lengths() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("segments.ply");
    let pos = vec![Point3::new(1.0, 2.0, 3.0), Point3::new(4.0, 5.0, 6.5)];
    let col = vec![[10, 20, 30], [200, 100, 0]];
    write_ply_colored(&path, &pos, &col).unwrap();
    let back = read_cloud(&path, &no_offset()).unwrap();
    assert_eq!(back.positions_m, pos);
    assert_eq!(back.colors, Some(col));
    assert_eq!(back.normals, None);

    let other = dir.path().join("bad.ply");
    let err = write_ply_colored(&other, &pos, &[[1, 2, 3]]).unwrap_err();
    assert!(matches!(err, OutputError::Serialise { .. }), "{err}");
    assert!(err.to_string().contains("bad.ply"));
    assert!(!other.exists(), "no partial file on error");
}

#[test]
fn ascii_ply_with_elements_around_vertex_normals_and_float_colours() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "hand.ply",
        b"ply\r\nformat ascii 1.0\r\ncomment hand written\r\n\
element camera 1\r\nproperty float view_px\r\nproperty list uchar int tags\r\n\
element vertex 3\r\nproperty double x\r\nproperty double y\r\nproperty double z\r\n\
property float nx\r\nproperty float ny\r\nproperty float nz\r\nproperty int flags\r\n\
property float red\r\nproperty float green\r\nproperty float blue\r\nproperty list uchar float extra\r\n\
element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n\
1.5 2 7 8\r\n\
5123456.789 1e3 -0.25 0 0 1 7 1 0.5 0 2 0.1 0.2\r\n\
\r\n\
.5 -1 2 1 0 0 0 0 0 1 0\r\n\
0 1 0 0 1 0 0 0.25 0.75 1 0\r\n\
3 0 1 2\r\n",
    );
    let c = read_cloud(&path, &no_offset()).unwrap();
    assert_eq!(
        c.positions_m,
        vec![
            Point3::new(5_123_456.789, 1000.0, -0.25),
            Point3::new(0.5, -1.0, 2.0),
            Point3::new(0.0, 1.0, 0.0)
        ]
    );
    assert_eq!(
        c.colors,
        Some(vec![[255, 128, 0], [0, 0, 255], [64, 191, 255]])
    );
    assert_eq!(
        c.normals,
        Some(vec![Vector3::z(), Vector3::x(), Vector3::y()])
    );
}

/// A binary PLY of `x y z` doubles and `red green blue` uchars, big or little endian.
fn binary_ply(big: bool, pts: &[([f64; 3], [u8; 3])], declared: usize) -> Vec<u8> {
    let enc = if big {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let mut b = format!(
        "ply\nformat {enc} 1.0\nelement vertex {declared}\nproperty double x\nproperty double y\n\
property double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    .into_bytes();
    for (p, c) in pts {
        for v in p {
            b.extend_from_slice(&if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            });
        }
        b.extend_from_slice(c);
    }
    b
}

#[test]
fn big_endian_ply_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let pts = [
        ([1.25, -2.5, 5_000_000.125], [1, 2, 3]),
        ([0.0, 1e-9, -3.0], [250, 0, 9]),
    ];
    let path = write(dir.path(), "be.ply", &binary_ply(true, &pts, 2));
    let c = read_cloud(&path, &no_offset()).unwrap();
    assert_eq!(
        c.positions_m,
        pts.iter()
            .map(|(p, _)| Point3::from(*p))
            .collect::<Vec<_>>()
    );
    assert_eq!(
        c.colors,
        Some(pts.iter().map(|(_, c)| *c).collect::<Vec<_>>())
    );
}

#[test]
fn pcd_ascii_with_packed_float_rgb_and_normals() {
    let dir = tempfile::tempdir().unwrap();
    let rgb = f32::from_bits(0x00FF_8001);
    let body = format!(
        "# .PCD v0.7 - hand written\nVERSION 0.7\nFIELDS x y z rgb normal_x normal_y normal_z\n\
SIZE 4 4 8 4 4 4 4\nTYPE F F F F F F F\nCOUNT 1 1 1 1 1 1 1\nWIDTH 3\nHEIGHT 1\n\
VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n\
1 2 3.5 {rgb:e} 0 0 1\nnan nan nan {rgb:e} 0 0 1\n-1 0.5 1e2 {rgb:e} 1 0 0\n"
    );
    let path = write(dir.path(), "hand.PCD", body.as_bytes());
    let c = read_cloud(&path, &no_offset()).unwrap();
    // The all-NaN point (PCL's "no return") is dropped.
    assert_eq!(
        c.positions_m,
        vec![Point3::new(1.0, 2.0, 3.5), Point3::new(-1.0, 0.5, 100.0)]
    );
    assert_eq!(c.colors, Some(vec![[255, 128, 1]; 2]));
    assert_eq!(c.normals, Some(vec![Vector3::z(), Vector3::x()]));
}

#[test]
fn pcd_binary_with_uint_rgba_and_padding() {
    let dir = tempfile::tempdir().unwrap();
    let mut b =
        b"VERSION 0.7\nFIELDS x y z _ rgba\nSIZE 8 8 8 1 4\nTYPE F F F U U\nCOUNT 1 1 1 3 1\n\
WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n"
            .to_vec();
    let pts = [
        ([4_500_000.001, 1.0, -2.0], 0xFF0A_141Eu32),
        ([0.5, 0.25, 0.125], 0x00FF_FFFF),
    ];
    for (p, c) in pts {
        for v in p {
            b.extend_from_slice(&f64::to_le_bytes(v));
        }
        b.extend_from_slice(&[9, 9, 9]);
        b.extend_from_slice(&c.to_le_bytes());
    }
    let path = write(dir.path(), "bin.pcd", &b);
    let c = read_cloud(&path, &no_offset()).unwrap();
    assert_eq!(
        c.positions_m,
        vec![
            Point3::new(4_500_000.001, 1.0, -2.0),
            Point3::new(0.5, 0.25, 0.125)
        ]
    );
    assert_eq!(c.colors, Some(vec![[10, 20, 30], [255, 255, 255]]));

    // One byte short of the two records: truncated, not a panic.
    let path = write(dir.path(), "short.pcd", &b[..b.len() - 1]);
    assert!(matches!(read_err(&path), CloudReadError::Truncated { .. }));
}

#[test]
fn text_formats_separators_header_comments_colours() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write(
        dir.path(),
        "pts.csv",
        b"\xEF\xBB\xBFX,Y,Z,R,G,B,label\n# a comment line\n1,2,3,10,20,30,a\n\n4;5;6;255;0;1;b # trailing\n 7\t8 9 0 0 0 c\n",
    );
    let c = read_cloud(&csv, &no_offset()).unwrap();
    assert_eq!(
        c.positions_m,
        vec![
            Point3::new(1.0, 2.0, 3.0),
            Point3::new(4.0, 5.0, 6.0),
            Point3::new(7.0, 8.0, 9.0)
        ]
    );
    assert_eq!(c.colors, Some(vec![[10, 20, 30], [255, 0, 1], [0, 0, 0]]));

    // Leica .pts: count line, then x y z intensity r g b.
    let pts = write(
        dir.path(),
        "scan.pts",
        b"2\n1 2 3 -1200 9 8 7\n4 5 6 300 1 2 3\n",
    );
    let c = read_cloud(&pts, &no_offset()).unwrap();
    assert_eq!(c.colors, Some(vec![[9, 8, 7], [1, 2, 3]]));

    // Three columns: no colours. Units and a fixed offset, in f64.
    let xyz = write(
        dir.path(),
        "a.XYZ",
        b"16404000.5 1000 10\n16404010.5 1010 20\n",
    );
    let opts = ReadOptions {
        units_to_m: 0.3048,
        offset: OffsetMode::Fixed(Vector3::new(5_000_000.0, 300.0, 0.0)),
    };
    let c = read_cloud(&xyz, &opts).unwrap();
    assert!(c.colors.is_none());
    assert_eq!(c.offset_m, Vector3::new(5_000_000.0, 300.0, 0.0));
    assert!((c.positions_m[0].x - (16_404_000.5 * 0.3048 - 5_000_000.0)).abs() < 1e-9);
    assert!((c.positions_m[1].y - 7.848).abs() < 1e-9);

    // Auto: (round(centre x), round(centre y), floor(min z)).
    let c = read_cloud(
        &xyz,
        &ReadOptions {
            units_to_m: 1.0,
            offset: OffsetMode::Auto,
        },
    )
    .unwrap();
    assert_eq!(c.offset_m, Vector3::new(16_404_006.0, 1005.0, 10.0));
    assert_eq!(c.positions_m[0], Point3::new(-5.5, -5.0, 0.0));
}

// --------------------------------------------------------------- bad input

#[test]
fn empty_file_is_reported_as_empty() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["empty.ply", "empty.pcd", "empty.laz", "empty.xyz"] {
        let path = write(dir.path(), name, b"");
        assert!(
            matches!(read_err(&path), CloudReadError::Empty { .. }),
            "{name}"
        );
    }
    let path = write(dir.path(), "comments.txt", b"# nothing\n\n   \n");
    assert!(matches!(read_err(&path), CloudReadError::NoPoints { .. }));
}

#[test]
fn truncated_binary_ply_body() {
    let dir = tempfile::tempdir().unwrap();
    let pts = [([1.0, 2.0, 3.0], [1, 2, 3]), ([4.0, 5.0, 6.0], [4, 5, 6])];
    let full = binary_ply(false, &pts, 3); // header says 3 vertices, body has 2
    let path = write(dir.path(), "trunc.ply", &full);
    let err = read_err(&path);
    assert!(matches!(err, CloudReadError::Truncated { .. }), "{err}");
    assert!(err.to_string().contains("vertex 2 of 3"), "{err}");

    let path = write(dir.path(), "midrecord.ply", &full[..full.len() - 5]);
    assert!(matches!(read_err(&path), CloudReadError::Truncated { .. }));

    let path = write(
        dir.path(),
        "noend.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n",
    );
    let err = read_err(&path);
    assert!(matches!(err, CloudReadError::BadHeader { .. }), "{err}");
    assert!(err.to_string().contains("end_header"), "{err}");
}

#[test]
fn ply_renamed_to_pcd_is_wrong_magic() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(BUNNY).unwrap();
    let path = write(dir.path(), "bunny.pcd", &bytes[..4000]);
    let err = read_err(&path);
    assert!(
        matches!(err, CloudReadError::WrongMagic { format: "PCD", .. }),
        "{err}"
    );
    assert!(err.to_string().contains("ply"), "{err}");

    let path = write(dir.path(), "bunny.las", &bytes[..4000]);
    assert!(matches!(read_err(&path), CloudReadError::WrongMagic { .. }));
    let path = write(dir.path(), "lamp.ply", &std::fs::read(LAMPPOST).unwrap());
    assert!(matches!(
        read_err(&path),
        CloudReadError::WrongMagic { format: "PLY", .. }
    ));
}

#[test]
fn nan_coordinate_in_xyz_names_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "nan.xyz", b"x y z\n1 2 3\nNaN 2 3\n");
    let err = read_err(&path);
    assert_eq!(non_finite_at(&err), Some((1, Some(3))), "{err}");
    assert!(err_text_has_line(&path, "line 3"));

    let path = write(dir.path(), "short.txt", b"1 2 3\n1 2\n");
    let err = read_err(&path);
    assert!(
        matches!(err, CloudReadError::Parse { line: Some(2), .. }),
        "{err}"
    );
}

fn err_text_has_line(path: &Path, what: &str) -> bool {
    read_cloud(path, &ReadOptions::default())
        .unwrap_err()
        .to_string()
        .contains(what)
}

/// A NaN or inf coordinate in binary PLY, ASCII PLY and ASCII PCD: the point's index, and
/// the line where the format has lines.
#[test]
fn non_finite_coordinate_in_ply_and_pcd() {
    let dir = tempfile::tempdir().unwrap();
    let pts = [
        ([1.0, 2.0, 3.0], [1, 2, 3]),
        ([4.0, f64::NAN, 6.0], [4, 5, 6]),
    ];
    for (name, bytes, at) in [
        ("nan.ply", binary_ply(false, &pts, 2), (1, None)),
        (
            "nan_ascii.ply",
            b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 nan 2\n".to_vec(),
            (1, Some(9)),
        ),
        (
            "inf.pcd",
            b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\n1 inf 3\n".to_vec(),
            (1, Some(11)),
        ),
    ] {
        let err = read_err(&write(dir.path(), name, &bytes));
        assert_eq!(non_finite_at(&err), Some(at), "{name}: {err}");
    }
}

#[test]
fn ply_whose_x_is_a_list_names_the_property() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "listx.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty list uchar float x\nproperty float y\nproperty float z\nend_header\n1 0.5 2 3\n",
    );
    let err = read_err(&path);
    let CloudReadError::UnsupportedType {
        ref property,
        ref found,
        ..
    } = err
    else {
        panic!("expected UnsupportedType, got {err}");
    };
    assert_eq!(
        (property.as_str(), found.as_str()),
        ("x", "list uchar float")
    );
    assert!(err.to_string().contains("\"x\""), "{err}");

    let path = write(
        dir.path(),
        "noz.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n",
    );
    assert!(matches!(
        read_err(&path),
        CloudReadError::MissingField { .. }
    ));
}

#[test]
fn las_with_zero_points_is_no_points() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("zero.las");
    let mut w = las::Writer::from_path(&path, las::Header::default()).unwrap();
    w.close().unwrap();
    drop(w);
    let err = read_err(&path);
    assert!(matches!(err, CloudReadError::NoPoints { .. }), "{err}");
}

#[test]
fn corrupt_pcd_and_laz_give_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(SAMP11).unwrap();
    // Body cut in half.
    let path = write(dir.path(), "half.pcd", &bytes[..bytes.len() / 2]);
    assert!(matches!(read_err(&path), CloudReadError::Truncated { .. }));
    // Header claims one point more than the compressed block holds (pcd-rs alone would panic).
    let text = String::from_utf8_lossy(&bytes[..400]).to_string();
    let hdr_end = text.find("DATA binary_compressed\n").unwrap() + "DATA binary_compressed\n".len();
    let n: usize = text
        .split("POINTS ")
        .nth(1)
        .unwrap()
        .split('\n')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let mut edited = text[..hdr_end]
        .replace(&format!("POINTS {n}"), &format!("POINTS {}", n + 1))
        .into_bytes();
    edited.extend_from_slice(&bytes[hdr_end..]);
    let path = write(dir.path(), "more.pcd", &edited);
    assert!(matches!(read_err(&path), CloudReadError::Parse { .. }));

    let laz = std::fs::read(AUTZEN).unwrap();
    let path = write(dir.path(), "half.laz", &laz[..laz.len() / 2]);
    let err = read_err(&path);
    assert!(
        matches!(
            err,
            CloudReadError::Truncated { .. } | CloudReadError::Las { .. }
        ),
        "{err}"
    );
}

#[test]
fn unknown_extension_lists_accepted_ones() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "cloud.e57", b"whatever");
    let err = read_err(&path);
    assert!(
        matches!(err, CloudReadError::UnknownExtension { ref extension, .. } if extension == "e57")
    );
    let msg = err.to_string();
    for ext in [".ply", ".pcd", ".las", ".laz", ".xyz", ".csv"] {
        assert!(msg.contains(ext), "{msg}");
    }
    let path = write(dir.path(), "noext", b"1 2 3\n");
    assert!(matches!(
        read_err(&path),
        CloudReadError::UnknownExtension { .. }
    ));
}

#[test]
fn missing_file_and_bad_options() {
    let path = Path::new("/nonexistent/dir/missing_cloud.ply");
    assert!(matches!(read_err(path), CloudReadError::Open { .. }));
    let opts = ReadOptions {
        units_to_m: 0.0,
        offset: OffsetMode::Auto,
    };
    let err = read_cloud(Path::new(BUNNY), &opts).unwrap_err();
    assert!(matches!(err, CloudReadError::BadOptions { .. }), "{err}");
}
