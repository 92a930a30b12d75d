//! Rendering the real scenes on the real EGL driver, and the files it makes.
//!
//! Where EGL does not work the rendering tests print why and pass, unless
//! `FEINT_REQUIRE_RENDER=1` (which `./x test` sets where it installed EGL)
//! or `CI=true` (CI must render). `FEINT_RENDER_FRAMES=DIR` saves each game's frame
//! there as a PNG to look at.

use feint_assets::Assets;
use feint_games::{Game, GameKind, GameOptions, MujocoGame};
use feint_render::video::VideoWriter;
use feint_render::{Caption, Frame, GlError, RenderError, RenderSettings, Renderer, TwoShot};

fn assets() -> Assets {
    Assets::resolve(None).ok().filter(|a| a.root().exists()).unwrap_or_else(|| {
        Assets::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition"))
    })
}

/// A renderer, or `None` (with the reason printed) where this machine has no working EGL.
fn renderer(game: &MujocoGame, settings: &RenderSettings) -> Option<Renderer> {
    match Renderer::new(game.sim(), settings) {
        Ok(r) => Some(r),
        Err(e)
            if std::env::var("FEINT_REQUIRE_RENDER").is_ok_and(|v| v == "1")
                || std::env::var("CI").is_ok_and(|v| v == "true") =>
        {
            panic!("FEINT_REQUIRE_RENDER=1 or CI=true, but rendering fails: {e}")
        }
        Err(e) => {
            eprintln!("SKIPPED: rendering is unavailable here: {e}");
            None
        }
    }
}

/// A game a few steps into an episode, agents pushing with a fixed action.
fn game_in_play(kind: GameKind, steps: usize) -> MujocoGame {
    let mut game = kind.build(&assets(), GameOptions::default()).unwrap();
    game.reset(3);
    let acts = game.spec().act_dim.map(|n| vec![0.2f32; n]);
    for _ in 0..steps {
        game.step([&acts[0], &acts[1]]);
    }
    game
}

fn save_png(frame: &Frame, name: &str) {
    let Ok(dir) = std::env::var("FEINT_RENDER_FRAMES") else { return };
    std::fs::create_dir_all(&dir).unwrap();
    let file = std::fs::File::create(format!("{dir}/{name}.png")).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), frame.width, frame.height);
    enc.set_color(png::ColorType::Rgb);
    enc.write_header().unwrap().write_image_data(&frame.rgb).unwrap();
}

#[test]
fn every_game_renders_both_agents() {
    let settings = RenderSettings::default();
    for kind in GameKind::ALL {
        let mut game = game_in_play(kind, 10);
        let Some(mut r) = renderer(&game, &settings) else { return };
        let shot = TwoShot::new(game.sim(), 640.0 / 480.0);
        let caption = Caption { top_left: kind.name().into(), top_right: "step 10".into(), banner: None };
        let frame = r.render(game.sim_mut(), &shot, &caption);
        save_png(&frame, kind.name());
        assert_eq!(frame.rgb.len(), 640 * 480 * 3);

        // Not blank: the pixels vary.
        let n = frame.rgb.len() as f64;
        let mean = frame.rgb.iter().map(|&v| v as f64).sum::<f64>() / n;
        let var = frame.rgb.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
        assert!(var > 100.0, "{kind}: the frame is nearly uniform (variance {var:.1})");

        // Both agents are in view, each in its own colour.
        let seg = r.segment(game.sim_mut(), &shot);
        let sim = game.sim();
        let mut mean_colour = Vec::new();
        for agent in 0..2 {
            let geoms = &sim.agents[agent].geoms;
            let pixels: Vec<usize> =
                (0..seg.len()).filter(|&i| seg[i] >= 0 && geoms.contains(&(seg[i] as usize))).collect();
            assert!(pixels.len() > 300, "{kind}: agent {agent} covers only {} pixels", pixels.len());
            let c = [0, 1, 2]
                .map(|k| pixels.iter().map(|&i| frame.rgb[3 * i + k] as f64).sum::<f64>() / pixels.len() as f64);
            mean_colour.push(c);
        }
        let diff: f64 = (0..3).map(|k| (mean_colour[0][k] - mean_colour[1][k]).abs()).sum();
        assert!(diff > 30.0, "{kind}: the two agents look alike ({:?} vs {:?})", mean_colour[0], mean_colour[1]);
        eprintln!("{kind}: variance {var:.0}, agent colours {:.0?} and {:.0?}", mean_colour[0], mean_colour[1]);
    }
}

#[test]
fn a_missing_egl_library_is_a_clear_error() {
    let game = game_in_play(GameKind::SumoAnts, 0);
    let settings = RenderSettings { egl_library: "libfeint-no-such-egl.so.1".into(), ..RenderSettings::default() };
    match Renderer::new(game.sim(), &settings) {
        Err(RenderError::Gl(GlError::NoLibrary { library, .. })) => assert_eq!(library, "libfeint-no-such-egl.so.1"),
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("rendered without the library"),
    }
}

#[test]
fn a_gif_decodes_with_its_frames() {
    let settings = RenderSettings { width: 160, height: 120, ..RenderSettings::default() };
    let mut game = game_in_play(GameKind::YouShallNotPass, 0);
    let Some(mut r) = renderer(&game, &settings) else { return };
    let dir = std::env::temp_dir().join(format!("feint-render-test-{}", std::process::id()));
    let path = dir.join("clip.gif");
    let mut video = VideoWriter::create(&path, 160, 120, 33.0).unwrap();
    let mut shot = TwoShot::new(game.sim(), 160.0 / 120.0);
    let acts = game.spec().act_dim.map(|n| vec![0.3f32; n]);
    let mut frames = 0;
    for step in 0..12 {
        game.step([&acts[0], &acts[1]]);
        shot.follow(game.sim());
        let frame =
            r.render(game.sim_mut(), &shot, &Caption { top_left: format!("step {step}"), ..Caption::default() });
        video.push(&frame, if step == 11 { 33 } else { 1 }).unwrap();
        frames += 1;
    }
    assert_eq!(video.finish().unwrap(), path);

    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(std::fs::File::open(&path).unwrap()).unwrap();
    assert_eq!((decoder.width(), decoder.height()), (160, 120));
    let (mut decoded, mut delays) = (0, Vec::new());
    while let Some(f) = decoder.read_next_frame().unwrap() {
        decoded += 1;
        delays.push(f.delay);
    }
    assert_eq!(decoded, frames);
    assert_eq!(delays[0], 3);
    assert_eq!(*delays.last().unwrap(), 100, "the last frame holds for a second");
    std::fs::remove_dir_all(&dir).unwrap();
}
