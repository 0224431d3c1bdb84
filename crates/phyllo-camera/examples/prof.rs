use std::time::Instant;
fn main() {
    let board = phyllo_camera::board::Board::new(9, 6, 1.0).unwrap();
    let mut imgs = Vec::new();
    let t = Instant::now();
    for e in std::fs::read_dir("/work/shared/data/opencv_stereo_chessboard_9x6").unwrap() {
        let p = e.unwrap().path();
        if p.extension().map_or(false, |x| x == "jpg") {
            let g = match phyllo_image::io::read(&p).unwrap() {
                phyllo_image::io::DynImage::GrayU8(g) => g,
                phyllo_image::io::DynImage::RgbU8(c) => phyllo_image::color::rgb_to_gray(&c),
                _ => panic!(),
            };
            imgs.push(g);
        }
    }
    println!("decode {:.3}", t.elapsed().as_secs_f64());
    for refine in [None, Some(5)] {
        let t = Instant::now();
        for g in &imgs {
            phyllo_camera::board::detect(
                g,
                &board,
                &phyllo_camera::board::DetectOptions {
                    refine_radius_px: refine,
                    ..Default::default()
                },
            )
            .unwrap();
        }
        println!("detect refine {refine:?} {:.3}", t.elapsed().as_secs_f64());
    }
}
