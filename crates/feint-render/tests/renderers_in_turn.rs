//! A renderer made after another was dropped still draws, in a process of
//! its own. (`feint demo` crashed this way when the first renderer's libEGL
//! was unloaded; this sequence alone did not reproduce it, the demo did.)

use feint_assets::Assets;
use feint_games::{GameKind, GameOptions};
use feint_render::{Caption, RenderSettings, Renderer, TwoShot};

#[test]
fn a_second_renderer_after_the_first_is_dropped() {
    let assets = Assets::resolve(None).ok().filter(|a| a.root().exists()).unwrap_or_else(|| {
        Assets::at(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition"))
    });
    let mut game = GameKind::SumoAnts.build(&assets, GameOptions::default()).unwrap();
    let settings = RenderSettings { width: 64, height: 48, ..RenderSettings::default() };
    for _ in 0..2 {
        let mut r = match Renderer::new(game.sim(), &settings) {
            Ok(r) => r,
            Err(e)
                if std::env::var("FEINT_REQUIRE_RENDER").as_deref() != Ok("1")
                    && std::env::var("CI").as_deref() != Ok("true") =>
            {
                eprintln!("SKIPPED: rendering is unavailable here: {e}");
                return;
            }
            Err(e) => panic!("FEINT_REQUIRE_RENDER=1 or CI=true, but rendering fails: {e}"),
        };
        let shot = TwoShot::new(game.sim(), 64.0 / 48.0);
        let frame = r.render(game.sim_mut(), &shot, &Caption::default());
        assert!(frame.rgb.iter().any(|&v| v != frame.rgb[0]));
    }
}
