//! Saves chosen frames of a GIF as PNGs, to look at a video's pictures:
//! `cargo run --release -p feint-render --example gif_frames -- IN.gif OUTDIR 0 40 -1`
//! (frame indices; -1 is the last).
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, input, out, picks @ ..] = args.as_slice() else {
        eprintln!("usage: gif_frames IN.gif OUTDIR INDEX...");
        std::process::exit(2);
    };
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(std::fs::File::open(input).expect("open the GIF")).expect("a GIF");
    let (w, h) = (decoder.width() as usize, decoder.height() as usize);
    let mut canvas = vec![0u8; w * h * 4];
    let mut frames = Vec::new();
    while let Some(f) = decoder.read_next_frame().expect("a frame") {
        for y in 0..f.height as usize {
            for x in 0..f.width as usize {
                let src = &f.buffer[4 * (y * f.width as usize + x)..][..4];
                if src[3] != 0 {
                    let dst = 4 * ((y + f.top as usize) * w + x + f.left as usize);
                    canvas[dst..dst + 4].copy_from_slice(src);
                }
            }
        }
        frames.push(canvas.clone());
    }
    std::fs::create_dir_all(out).expect("make OUTDIR");
    for p in picks {
        let i: i64 = p.parse().expect("a frame index");
        let i = if i < 0 { frames.len() as i64 + i } else { i } as usize;
        let path = format!("{out}/frame-{i}.png");
        let mut enc =
            png::Encoder::new(std::io::BufWriter::new(std::fs::File::create(&path).unwrap()), w as u32, h as u32);
        enc.set_color(png::ColorType::Rgba);
        enc.write_header().unwrap().write_image_data(&frames[i]).unwrap();
        println!("{path}");
    }
    println!("{} frames", frames.len());
}
