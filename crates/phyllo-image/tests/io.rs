//! Image I/O: round trips, the real data sets, and bad files.

mod common;

use common::{data_file, png_header, scratch, tiff_header};
use phyllo_image::io::{self, DynImage, Format, ReadLimits};
use phyllo_image::{GrayF32, Image, ImageError};

fn sample_u8(w: usize, h: usize) -> Image<u8> {
    Image::from_fn(w, h, |x, y| ((x * 37 + y * 101) % 256) as u8)
}

fn sample_u16(w: usize, h: usize) -> Image<u16> {
    Image::from_fn(w, h, |x, y| ((x * 3001 + y * 7919) % 65536) as u16)
}

#[test]
fn lossless_round_trips() {
    let dir = scratch("round_trips");
    let (w, h) = (37, 23);
    let rgb8 = Image::from_fn(w, h, |x, y| {
        [(x * 7) as u8, (y * 11) as u8, ((x + y) * 3) as u8]
    });
    let rgb16 = Image::from_fn(w, h, |x, y| {
        [(x * 1700) as u16, (y * 2800) as u16, 65535 - (x * y) as u16]
    });
    let f32img = GrayF32::from_fn(w, h, |x, y| {
        if x == 3 && y == 4 {
            f32::INFINITY
        } else {
            x as f32 * 0.25 - y as f32 * 1e3
        }
    });
    let rgbf = Image::from_fn(w, h, |x, y| [x as f32, -(y as f32), 0.5]);
    let cases: Vec<(&str, DynImage)> = vec![
        ("g8.png", DynImage::GrayU8(sample_u8(w, h))),
        ("g16.png", DynImage::GrayU16(sample_u16(w, h))),
        ("rgb8.png", DynImage::RgbU8(rgb8.clone())),
        ("rgb16.png", DynImage::RgbU16(rgb16.clone())),
        ("g8.tif", DynImage::GrayU8(sample_u8(w, h))),
        ("g16.tif", DynImage::GrayU16(sample_u16(w, h))),
        ("f32.tif", DynImage::GrayF32(f32img.clone())),
        ("rgb8.tif", DynImage::RgbU8(rgb8.clone())),
        ("rgb16.tiff", DynImage::RgbU16(rgb16)),
        ("g8.pgm", DynImage::GrayU8(sample_u8(w, h))),
        ("g16.pgm", DynImage::GrayU16(sample_u16(w, h))),
        ("f32.pfm", DynImage::GrayF32(f32img)),
        ("rgbf.pfm", DynImage::RgbF32(rgbf)),
    ];
    for (name, img) in cases {
        let p = dir.join(name);
        io::write(&p, &img).unwrap_or_else(|e| panic!("{name}: {e}"));
        let back = io::read(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            back == img,
            "{name}: read back {} {:?}, differs from what was written",
            back.pixel_type(),
            back.size()
        );
    }
    // JPEG is lossy: quality 95 keeps a smooth image within a few gray levels.
    let smooth = Image::from_fn(64, 48, |x, y| (x * 2 + y) as u8);
    let p = dir.join("g8.jpg");
    io::write(&p, &DynImage::GrayU8(smooth.clone())).expect("write jpeg");
    let DynImage::GrayU8(back) = io::read(&p).expect("read jpeg") else {
        panic!("gray JPEG read as another type")
    };
    let worst = back
        .as_slice()
        .iter()
        .zip(smooth.as_slice())
        .map(|(a, b)| a.abs_diff(*b))
        .max();
    assert!(worst <= Some(3), "JPEG error {worst:?}");
}

#[test]
fn pfm_rows_are_stored_bottom_to_top() {
    let dir = scratch("pfm_order");
    // Written by hand: 2×2, little-endian, bottom row (2, 3) first, then top row (0, 1).
    let mut bytes = b"Pf\n2 2\n-1.0\n".to_vec();
    for v in [2.0f32, 3.0, 0.0, 1.0] {
        bytes.extend(v.to_le_bytes());
    }
    let p = dir.join("order.pfm");
    std::fs::write(&p, &bytes).expect("write");
    let img = io::read_pfm(&p).expect("read");
    assert_eq!(img.as_slice(), &[0.0, 1.0, 2.0, 3.0]);
    // Big-endian (positive scale) too.
    let mut be = b"Pf\n2 1\n1.0\n".to_vec();
    be.extend(5.0f32.to_be_bytes());
    be.extend(6.0f32.to_be_bytes());
    std::fs::write(&p, &be).expect("write");
    assert_eq!(io::read_pfm(&p).expect("read").as_slice(), &[5.0, 6.0]);
    // Writing produces the same bytes as the hand-made file.
    let out = dir.join("written.pfm");
    io::write(
        &out,
        &DynImage::GrayF32(GrayF32::from_vec(2, 2, vec![0.0, 1.0, 2.0, 3.0]).expect("size")),
    )
    .expect("write");
    let written = std::fs::read(&out).expect("read back");
    assert_eq!(&written[written.len() - 16..], &bytes[bytes.len() - 16..]);
}

#[test]
fn reads_the_real_data_sets() {
    let gt =
        io::read_pfm(data_file("middlebury2014_Q_Jadeplant/disp0GT.pfm")).expect("Jadeplant GT");
    assert_eq!(gt.size(), (659, 497));
    let unknown = gt.as_slice().iter().filter(|v| v.is_infinite()).count();
    assert!(
        unknown > 1000,
        "Jadeplant GT marks occlusions as +inf, found {unknown}"
    );
    let (lo, hi) = gt.finite_range().expect("finite values");
    assert!(lo > 0.0 && hi < 300.0, "disparity range {lo}..{hi}");
    let nan = gt.clone().unknown_to_nan();
    assert_eq!(
        nan.as_slice().iter().filter(|v| v.is_nan()).count(),
        unknown
    );

    let DynImage::GrayU8(tsukuba) = io::read(data_file(
        "middlebury2001_2003_Tsukuba_Teddy_Cones/Tsukuba/truedisp.pgm",
    ))
    .expect("PGM") else {
        panic!("Tsukuba ground truth is 8-bit PGM")
    };
    assert_eq!(tsukuba.size(), (384, 288));
    assert_eq!(tsukuba.as_slice().iter().max().map(|m| m / 16), Some(14));

    let aloe = io::read(data_file("middlebury2006_full_Aloe_opencv/aloeL.jpg")).expect("JPEG");
    assert_eq!((aloe.size(), aloe.channels()), ((1282, 1110), 3));

    let fluo = io::read(data_file("plantcv_testdata_plants/FLUO_TV_max.png")).expect("16-bit PNG");
    assert_eq!(fluo.pixel_type(), "gray u16");
    assert_eq!(fluo.size(), (1388, 1038));

    let setaria = io::read(data_file(
        "plantcv_testdata_plants/setaria_small_plant_rgb.png",
    ))
    .expect("RGBA PNG");
    assert_eq!(
        (setaria.pixel_type(), setaria.size()),
        ("rgb u8", (400, 335))
    );
    let mask = io::read_mask(data_file(
        "plantcv_testdata_plants/setaria_small_plant_mask.png",
    ))
    .expect("mask");
    assert!(mask.count() > 100 && mask.count() < mask.len() / 2);
}

fn expect_decode_error(path: &std::path::Path, format: Format) {
    match io::read(path) {
        Err(e @ ImageError::Decode { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains(&path.display().to_string()),
                "error names the file: {msg}"
            );
            assert!(msg.contains(format.name()), "error names the format: {msg}");
        }
        Err(other) => panic!("{}: expected a decode error, got {other}", path.display()),
        Ok(img) => panic!(
            "{}: expected a decode error, got a {} image",
            path.display(),
            img.pixel_type()
        ),
    }
}

#[test]
fn corrupt_and_truncated_files_are_errors_that_name_the_file() {
    let dir = scratch("bad_files");
    let good_png = dir.join("good.png");
    io::write(&good_png, &DynImage::GrayU8(sample_u8(64, 64))).expect("write");
    let png = std::fs::read(&good_png).expect("read");
    let truncated = dir.join("truncated.png");
    std::fs::write(&truncated, &png[..png.len() / 2]).expect("write");
    expect_decode_error(&truncated, Format::Png);
    let mut flipped = png.clone();
    let mid = flipped.len() / 2;
    for b in &mut flipped[mid..mid + 16] {
        *b ^= 0x5A;
    }
    let corrupt = dir.join("corrupt.png");
    std::fs::write(&corrupt, &flipped).expect("write");
    expect_decode_error(&corrupt, Format::Png);

    let jpg = std::fs::read(data_file("opencv_stereo_chessboard_9x6/left01.jpg")).expect("jpeg");
    let tj = dir.join("truncated.jpg");
    std::fs::write(&tj, &jpg[..400]).expect("write");
    expect_decode_error(&tj, Format::Jpeg);

    let tp = dir.join("truncated.pfm");
    let mut pfm = b"Pf\n10 10\n-1\n".to_vec();
    pfm.extend([0u8; 399]);
    std::fs::write(&tp, &pfm).expect("write");
    expect_decode_error(&tp, Format::Pfm);

    let tg = dir.join("truncated.pgm");
    std::fs::write(&tg, b"P5\n10 10\n255\n0123456789").expect("write");
    expect_decode_error(&tg, Format::Pgm);

    let bad_header = dir.join("bad.pgm");
    std::fs::write(&bad_header, b"P5\n10 abc\n255\n").expect("write");
    expect_decode_error(&bad_header, Format::Pgm);

    let nan_scale = dir.join("nan.pfm");
    std::fs::write(&nan_scale, b"Pf\n1 1\nnan\n\0\0\0\0").expect("write");
    expect_decode_error(&nan_scale, Format::Pfm);

    let tt = dir.join("truncated.tif");
    let tiff = tiff_header(4, 4);
    std::fs::write(&tt, &tiff[..150]).expect("write");
    expect_decode_error(&tt, Format::Tiff);

    let empty = dir.join("empty.png");
    std::fs::write(&empty, b"").expect("write");
    assert!(matches!(io::read(&empty), Err(ImageError::Decode { .. })));

    let text = dir.join("notes.png");
    std::fs::write(&text, b"this is not an image").expect("write");
    let e = io::read(&text).expect_err("text is not an image");
    assert!(
        matches!(e, ImageError::Unsupported { .. }) && e.to_string().contains("notes.png"),
        "{e}"
    );

    let missing = dir.join("missing.png");
    let e = io::read(&missing).expect_err("missing file");
    assert!(
        matches!(e, ImageError::Io { .. }) && e.to_string().contains("missing.png"),
        "{e}"
    );
}

#[test]
fn zero_sized_and_huge_headers_are_refused() {
    let dir = scratch("sizes");
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("zero.pgm", b"P5\n0 10\n255\n".to_vec()),
        ("zero.pfm", b"Pf\n10 0\n-1\n".to_vec()),
        ("zero.png", png_header(0, 10)),
    ];
    for (name, bytes) in cases {
        let p = dir.join(name);
        std::fs::write(&p, bytes).expect("write");
        match io::read(&p) {
            Err(ImageError::ZeroSized { .. }) => {}
            // PNG forbids zero sizes, so its decoder may reject the header itself.
            Err(ImageError::Decode { .. }) if name.ends_with(".png") => {}
            other => panic!(
                "{name}: expected zero-size error, got {:?}",
                other.map(|i| i.size())
            ),
        }
    }
    let huge: Vec<(&str, Vec<u8>)> = vec![
        ("huge.png", png_header(100_000, 100_000)),
        ("huge.pgm", b"P5\n100000 100000\n255\n".to_vec()),
        ("huge.pfm", b"Pf\n100000 100000\n-1\n".to_vec()),
        ("huge.tif", tiff_header(100_000, 100_000)),
        (
            "overflow.pgm",
            b"P5\n18446744073709551615 18446744073709551615\n255\n".to_vec(),
        ),
    ];
    for (name, bytes) in huge {
        let p = dir.join(name);
        std::fs::write(&p, bytes).expect("write");
        match io::read(&p) {
            Err(e @ ImageError::TooLarge { .. }) => assert!(e.to_string().contains(name), "{e}"),
            other => panic!(
                "{name}: expected TooLarge, got {:?}",
                other.map(|i| i.size())
            ),
        }
    }
    // A lower limit applies to genuine files too.
    let small = ReadLimits { max_pixels: 1000 };
    let p = dir.join("ok.pgm");
    io::write(&p, &DynImage::GrayU8(sample_u8(40, 30))).expect("write");
    assert!(matches!(
        io::read_with_limits(&p, &small),
        Err(ImageError::TooLarge {
            width: 40,
            height: 30,
            ..
        })
    ));
}

#[test]
fn writing_refuses_what_a_format_cannot_hold() {
    let dir = scratch("write_errors");
    let f = DynImage::GrayF32(GrayF32::new(3, 3, 1.0));
    let e = io::write(dir.join("float.png"), &f).expect_err("PNG cannot hold f32");
    assert!(
        e.to_string().contains("float.png") && e.to_string().contains("gray f32"),
        "{e}"
    );
    assert!(io::write(dir.join("image.bmp"), &f).is_err());
    let e = io::write(dir.join("no/such/folder/x.pfm"), &f).expect_err("missing folder");
    assert!(matches!(e, ImageError::Io { .. }));
}

/// PNG bytes encoded in memory are the bytes `write` puts in a `.png` file, and decode back.
#[test]
fn png_in_memory_is_the_file() {
    let dir = scratch("png_in_memory");
    for img in [
        DynImage::GrayU8(sample_u8(31, 17)),
        DynImage::RgbU8(sample_u8(31, 17).map(|v| [v, 255 - v, v / 2])),
    ] {
        let p = dir.join("a.png");
        io::write(&p, &img).expect("png round trip");
        let bytes = io::encode_png(&img, &p).expect("png round trip");
        assert_eq!(bytes, std::fs::read(&p).expect("png round trip"));
        let back = io::decode_bytes(&bytes, &p, &ReadLimits::default()).expect("png round trip");
        assert_eq!(back, img);
    }
    assert!(
        io::encode_png(
            &DynImage::GrayF32(GrayF32::new(2, 2, 0.5)),
            &dir.join("f.png")
        )
        .is_err()
    );
}
