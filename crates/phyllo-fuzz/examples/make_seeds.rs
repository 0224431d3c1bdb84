//! Writes the seed corpora of every fuzz target into `fuzz/corpus/TARGET/`:
//! `cargo run -p phyllo-fuzz --example make_seeds` (from the repository root). Small images
//! of every pixel type each decoder reads, written by phyllo's encoders; the rig files of
//! `data/`; a rendered canopy's `patches.csv` (the demo's); hand-written tables and settings.

use std::path::{Path, PathBuf};

use phyllo::image::io::{self, DynImage, Format};
use phyllo::image::{Image, RgbU8};
use phyllo::workflow::{Report, Workflow};

type Res = Result<(), Box<dyn std::error::Error>>;

fn put(target: &str, name: &str, bytes: impl AsRef<[u8]>) -> Res {
    let dir = PathBuf::from("fuzz/corpus").join(target);
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join(name), bytes)?;
    Ok(())
}

fn images() -> Res {
    let gray = Image::from_fn(7, 5, |x, y| (x * 37 + y * 11) as u8);
    let gray16 = Image::from_fn(6, 4, |x, y| (x * 9000 + y * 300) as u16);
    let rgb: RgbU8 = Image::from_fn(5, 3, |x, y| [(x * 50) as u8, (y * 80) as u8, 200]);
    let rgb16 = Image::from_fn(3, 2, |x, y| [(x * 20000) as u16, (y * 999) as u16, 7]);
    let f = Image::from_fn(4, 3, |x, y| x as f32 - 0.25 * y as f32);
    let mut f_unknown = f.clone();
    f_unknown.as_mut_slice()[3] = f32::INFINITY;
    let rgbf = Image::from_fn(2, 2, |x, y| [x as f32, y as f32, 0.5]);
    let name = Path::new("seed");
    let cases: Vec<(&str, Format, DynImage)> = vec![
        ("image_png", Format::Png, DynImage::GrayU8(gray.clone())),
        ("image_png", Format::Png, DynImage::GrayU16(gray16.clone())),
        ("image_png", Format::Png, DynImage::RgbU8(rgb.clone())),
        ("image_png", Format::Png, DynImage::RgbU16(rgb16.clone())),
        ("image_jpeg", Format::Jpeg, DynImage::GrayU8(gray.clone())),
        ("image_jpeg", Format::Jpeg, DynImage::RgbU8(rgb.clone())),
        ("image_tiff", Format::Tiff, DynImage::GrayU8(gray.clone())),
        (
            "image_tiff",
            Format::Tiff,
            DynImage::GrayU16(gray16.clone()),
        ),
        ("image_tiff", Format::Tiff, DynImage::RgbU8(rgb)),
        ("image_tiff", Format::Tiff, DynImage::RgbU16(rgb16)),
        ("image_tiff", Format::Tiff, DynImage::GrayF32(f.clone())),
        ("image_tiff", Format::Tiff, DynImage::RgbF32(rgbf.clone())),
        ("image_pgm", Format::Pgm, DynImage::GrayU8(gray)),
        ("image_pgm", Format::Pgm, DynImage::GrayU16(gray16)),
        ("image_pfm", Format::Pfm, DynImage::GrayF32(f)),
        ("image_pfm", Format::Pfm, DynImage::GrayF32(f_unknown)),
        ("image_pfm", Format::Pfm, DynImage::RgbF32(rgbf)),
    ];
    for (k, (target, format, img)) in cases.iter().enumerate() {
        let bytes = io::encode(img, *format, name)?;
        put(
            target,
            &format!("{k:02}-{}", img.pixel_type().replace(' ', "-")),
            bytes,
        )?;
    }
    put(
        "image_pgm",
        "ascii-p2",
        "P2\n# a comment\n3 2\n255\n0 128 255\n1 2 3\n",
    )?;
    put(
        "image_pfm",
        "big-endian",
        [
            b"Pf\n2 1\n1.0\n".as_slice(),
            &1.5f32.to_be_bytes(),
            &(-2f32).to_be_bytes(),
        ]
        .concat(),
    )?;
    Ok(())
}

fn rigs() -> Res {
    let calib = Path::new("data/middlebury2014_Q_Jadeplant/calib.txt");
    put("rig_middlebury", "jadeplant", std::fs::read(calib)?)?;
    for f in ["intrinsics.yml", "left_intrinsics.yml", "stereo_calib.xml"] {
        put(
            "rig_opencv",
            f,
            std::fs::read(Path::new("data/opencv_stereo_chessboard_9x6").join(f))?,
        )?;
    }
    let rig = phyllo::camera::rigfile::Rig::Stereo(phyllo::camera::middlebury::read(calib)?.rig);
    let tmp = std::env::temp_dir().join(format!("phyllo-seeds-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    put(
        "rig_toml",
        "stereo",
        phyllo::camera::rigfile::to_toml(&rig, calib)?,
    )?;
    if let phyllo::camera::rigfile::Rig::Stereo(s) = &rig {
        let mono = phyllo::camera::rigfile::Rig::Mono(s.left);
        put(
            "rig_toml",
            "mono",
            phyllo::camera::rigfile::to_toml(&mono, calib)?,
        )?;
    }
    for ext in ["yml", "xml"] {
        let p = tmp.join(format!("rig.{ext}"));
        phyllo::camera::rigfile::write(&p, &rig)?;
        put("rig_opencv", &format!("phyllo.{ext}"), std::fs::read(&p)?)?;
    }
    std::fs::remove_dir_all(&tmp)?;
    put(
        "scene",
        "leaflet",
        std::fs::read("examples/scenes/leaflet.toml")?,
    )?;
    Ok(())
}

fn clouds() -> Res {
    let cloud = phyllo::geometry::ply::PointCloud {
        points_mm: vec![[1.0, 2.0, 3.0], [-4.5, 0.0, 1e3]],
        colors: Some(vec![[255, 0, 7], [1, 2, 3]]),
        confidence: Some(vec![0.5, 1.0]),
        normals: Some(vec![[0.0, 0.0, 1.0], [0.6, 0.8, 0.0]]),
        patch_ids: Some(vec![3, -1]),
        comments: vec!["frame left camera, mm".into()],
    };
    put("ply", "binary", phyllo::geometry::ply::to_bytes(&cloud)?)?;
    put(
        "ply",
        "ascii",
        "ply\nformat ascii 1.0\ncomment hand-written\nelement vertex 2\nproperty float x\n\
         property float y\nproperty double z\nproperty uchar red\nproperty uchar green\n\
         property uchar blue\nend_header\n1 2 3 255 0 0\n-1.5 2e2 7 0 255 9\n",
    )?;
    Ok(())
}

fn tables() -> Res {
    put(
        "csv_layout",
        "plate",
        "plate,well,treatment,genotype,leaf,position,replicate\n\
         P1,A1,control,Col-0,1,base,1\nP1,A2,drought,\"Col-0, mutant\",2,tip,1\n# a comment\n\
         P2,B1,control,Ler,,middle,2\n",
    )?;
    put(
        "csv_captures",
        "captures",
        "capture,time_h,plate,well,first,second\nc0,0,P1,A1,img/a0.png,img/b0.png\n\
         c1,24.5,P1,A1,img/a1.png,img/b1.png\n",
    )?;
    put(
        "csv_captures",
        "with-references",
        "capture,time_h,plate,well,first,second,first_reference,second_reference\n\
         c0,0,P1,A1,a.png,b.png,ra.png,rb.png\n",
    )?;
    put(
        "csv_groups",
        "groups",
        "left,group\nl0.png,control\nl1.png,\"drought, severe\"\n",
    )?;
    put("csv_times", "times", "left,hours\nl0.png,0\nl1.png,12.5\n")?;
    put(
        "csv_tables",
        "observations",
        "capture,time_h,plate,well,plant_id,treatment,a2d_px,a2d_mm2,a3d_mm2,valid,status,reason\n\
         c0,0,P1,A1,P1-A1,control,1200,50.25,52.5,true,ok,\n",
    )?;
    put(
        "csv_tables",
        "growth",
        "plant_id,treatment,time_h,rgr_a2d_percent_per_h,rgr_a3d_percent_per_h,\
         rgr_a2d_percent_per_day,rgr_a3d_percent_per_day\nP1-A1,control,24,1.5,1.6,36,38.4\n",
    )?;
    put(
        "csv_tables",
        "orientations",
        "left,right,region,midvein_length_mm,midvein_inclination_deg,midvein_azimuth_deg,\
         roll_deg,dihedral_deg,left_half_points,right_half_points\n\
         t00.png,r00.png,leaflet 3,80.00,-52.50,90.00,3.00,181.00,900,880\n\
         t01.png,r01.png,leaflet 3,,,,,,,\n",
    )?;
    put(
        "csv_tables",
        "series",
        "group,hours,patches,mta_deg,mta_running_deg,fwhm_deg,mta_resampled_deg,\
         mta_resampled_sd_deg,mta_resampled_running_deg,budget_reached\n\
         control,0.0000,120,41.250,41.250,30.00,41.100,0.500,41.100,false\n",
    )?;
    put(
        "csv_light",
        "curves",
        "ppfd,etr,yield,npq\n0,0,0.8,0\n100,25.5,0.6,0.4\n400,60,0.35,1.2\n",
    )?;
    put(
        "csv_light",
        "times",
        "left,time,plot,treatment,block,slot\nl0.png,2026-06-21T12:00:00+02:00,p1,control,1,a\n",
    )?;
    put(
        "csv_light",
        "ppfd",
        "time,ppfd_dir_horizontal,ppfd_diffuse\n2026-06-21T12:00:00+02:00,1500,300\n",
    )?;
    Ok(())
}

fn settings() -> Res {
    put(
        "settings_leaf",
        "defaults",
        toml::to_string(&phyllo::leaf_angles::LeafAngleConfig::default())?,
    )?;
    put(
        "settings_discs",
        "defaults",
        toml::to_string(&phyllo::discs::DiscConfig::default())?,
    )?;
    put(
        "settings_other",
        "stereo",
        toml::to_string(&phyllo::stereo::StereoConfig::default())?,
    )?;
    put(
        "settings_other",
        "calibration",
        toml::to_string(&phyllo::calibration::CalibrationConfig::default())?,
    )?;
    put(
        "settings_other",
        "flow",
        toml::to_string(&phyllo::flow_depth::FlowDepthConfig::default())?,
    )?;
    put(
        "roi_json",
        "two",
        r#"[{"id": "leaf-1", "polygon": [[10, 10], [50.5, 12], [30, 40]]},
            {"id": "leaf-2", "polygon": [[0, 0], [5, 0], [5, 5], [0, 5]]}]"#,
    )?;
    put(
        "rules",
        "disc-workflow",
        toml::to_string(&phyllo_screen::rules::RulesFile::disc_workflow())?,
    )?;
    put(
        "screen_settings",
        "platform",
        toml::to_string(&phyllo_screen::PlatformSettings::default())?,
    )?;
    put(
        "http_params",
        "jobs",
        "state=error,dead&limit=20\nplate 1\0plate,well,treatment,genotype,leaf,position\nP1,A1,c,g,1,top\n\0\0",
    )?;
    put("http_params", "hours", "hours=48\n\0\0\0")?;
    Ok(())
}

fn patches() -> Res {
    let out = std::env::temp_dir().join(format!("phyllo-seeds-demo-{}", std::process::id()));
    let run = phyllo::demo::Demo::run(
        &(),
        &phyllo::demo::DemoConfig::default(),
        &phyllo::progress::Quiet,
    )?;
    let written = run.write(&out)?;
    for p in written {
        if p.file_name().is_some_and(|n| n == "patches.csv") {
            let text = std::fs::read_to_string(&p)?;
            let head: Vec<&str> = text.lines().take(6).collect();
            put("csv_patches", "demo", head.join("\n") + "\n")?;
        }
    }
    std::fs::remove_dir_all(&out)?;
    Ok(())
}

fn main() -> Res {
    images()?;
    rigs()?;
    clouds()?;
    tables()?;
    settings()?;
    patches()?;
    Ok(())
}
