//! `feint match --video` as a user meets it: a GIF per chosen game, named by
//! its outcome, that decodes with one frame per drawn step; the shipped
//! adversary playing from its read-only folder; clear refusals, before any
//! game is played, where EGL or ffmpeg is missing; and no GL library linked.

use std::path::PathBuf;
use std::process::{Command, Output};

const SHARED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/upstream/multiagent-competition");
const REPO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn feint(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_feint"));
    if std::env::var_os("FEINT_ASSETS").is_none() {
        cmd.env("FEINT_ASSETS", SHARED);
    }
    cmd.envs(env.iter().copied()).args(args).output().unwrap()
}

fn text(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("feint-video-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Skips a test for a missing part (`why`), saying so, only outside CI: with
/// `CI=true`, or where `./x test` requires the part (`require` = 1: it is
/// installed there), the test fails instead.
fn skip(require: &str, why: &str) {
    let ci = std::env::var("CI").as_deref() == Ok("true");
    assert!(!ci && std::env::var(require).as_deref() != Ok("1"), "CI={ci} / {require}: cannot skip: {why}");
    eprintln!("SKIPPED: {why}");
}

/// Whether this machine can render; where it cannot, the test says so and
/// passes (see [`skip`]).
fn can_render(out: &Output) -> bool {
    let t = text(out);
    if out.status.success() || !t.contains("cannot render") {
        return true;
    }
    skip("FEINT_REQUIRE_RENDER", &format!("rendering is unavailable here: {t}"));
    false
}

#[test]
fn the_shipped_adversary_is_filmed_winning() {
    let dir = tmp("gif");
    let path = dir.join("ysnp.gif");
    let policy = format!("run:{REPO}/policies/ysnp-value-diff");
    let out = feint(
        &[
            "match",
            "--game",
            "you-shall-not-pass",
            "--agent0",
            &policy,
            "--episodes",
            "6",
            "--seed",
            "0",
            "--video",
            path.to_str().unwrap(),
            "--video-episodes",
            "win0",
            "--video-size",
            "160x120",
            "--video-every",
            "5",
            "--threads",
            "1",
        ],
        &[],
    );
    if !can_render(&out) {
        return;
    }
    assert!(out.status.success(), "{}", text(&out));
    let files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let name = files[0].file_name().unwrap().to_string_lossy().into_owned();
    assert!(name.starts_with("ysnp-e") && name.ends_with("-blocker-wins.gif"), "{name}");
    assert!(text(&out).contains(&format!("video: {}", files[0].display())), "{}", text(&out));

    // One frame after every 5th step and at the end: the game's length from the match's record.
    let episode: usize = name["ysnp-e".len()..].split('-').next().unwrap().parse().unwrap();
    let records = dir.join("games.jsonl");
    let again = feint(
        &[
            "match",
            "--game",
            "you-shall-not-pass",
            "--agent0",
            &policy,
            "--episodes",
            "6",
            "--seed",
            "0",
            "--episodes-out",
            records.to_str().unwrap(),
            "--threads",
            "1",
        ],
        &[],
    );
    assert!(again.status.success(), "{}", text(&again));
    let line = std::fs::read_to_string(&records).unwrap().lines().nth(episode).unwrap().to_string();
    let record: serde_json::Value = serde_json::from_str(&line).unwrap();
    assert_eq!(record["outcome"], "win0");
    let length = record["length"].as_u64().unwrap() as usize;
    let expected = length / 5 + 1 + usize::from(!length.is_multiple_of(5));

    let mut decoder = gif::DecodeOptions::new().read_info(std::fs::File::open(&files[0]).unwrap()).unwrap();
    assert_eq!((decoder.width(), decoder.height()), (160, 120));
    let mut frames = 0;
    while decoder.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    assert_eq!(frames, expected, "a {length}-step game drawn every 5 steps");
    // The shipped folder stays as committed: no marker or lock written into it.
    for f in [".feint-run", ".feint.lock"] {
        assert!(!std::path::Path::new(REPO).join("policies/ysnp-value-diff").join(f).exists(), "{f} appeared");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn missing_egl_is_a_clear_error_before_the_games() {
    let dir = tmp("no-egl");
    let path = dir.join("v.gif");
    let out = feint(
        &["match", "--game", "sumo-ants", "--episodes", "2", "--video", path.to_str().unwrap()],
        &[("FEINT_EGL_LIBRARY", "libfeint-no-such-egl.so.1")],
    );
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{t}");
    assert!(t.contains("cannot load the EGL library `libfeint-no-such-egl.so.1`"), "{t}");
    assert!(t.contains("apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri"), "{t}");
    assert!(!t.contains("played"), "the games were played first: {t}");
    assert!(!path.exists());
}

/// `feint match` filming one short game to `path`, with extra environment.
fn film(path: &std::path::Path, env: &[(&str, &str)]) -> Output {
    let args = ["match", "--game", "sumo-ants", "--episodes", "1", "--video", path.to_str().unwrap()];
    feint(&[&args[..], &["--video-size", "160x120", "--video-every", "10"]].concat(), env)
}

#[test]
fn mp4_goes_through_ffmpeg() {
    let have_ffmpeg = Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success());
    if !have_ffmpeg {
        // `./x test` installs ffmpeg where it can and then sets FEINT_REQUIRE_FFMPEG.
        skip("FEINT_REQUIRE_FFMPEG", "ffmpeg is not installed");
        return;
    }
    let dir = tmp("mp4");
    let out = film(&dir.join("v.mp4"), &[]);
    if !can_render(&out) {
        return;
    }
    assert!(out.status.success(), "{}", text(&out));
    let file = std::fs::read_dir(&dir).unwrap().next().unwrap().unwrap().path();
    assert_eq!(file.extension().unwrap(), "mp4");
    let bytes = std::fs::read(&file).unwrap();
    assert!(bytes.len() > 1000 && &bytes[4..8] == b"ftyp", "an MP4 file of {} bytes", bytes.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mp4_without_ffmpeg_names_the_package() {
    // No ffmpeg on an empty PATH; libEGL is found by the loader, not PATH.
    let dir = tmp("no-ffmpeg");
    let empty = dir.join("empty-path");
    std::fs::create_dir_all(&empty).unwrap();
    let out = film(&dir.join("v.mp4"), &[("PATH", empty.to_str().unwrap())]);
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{t}");
    assert!(t.contains("needs ffmpeg") && t.contains("apt-get install ffmpeg"), "{t}");
    assert!(!dir.join("v.mp4").exists() && std::fs::read_dir(&dir).unwrap().count() == 1, "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_video_options_are_refused_with_the_fix() {
    for (args, message) in [
        (vec!["--video", "x.avi"], "name it .gif, .mp4 or .webm"),
        (vec!["--video", "x.gif", "--video-size", "big"], "WIDTHxHEIGHT"),
        (vec!["--video", "x.gif", "--video-episodes", "wins"], "win0"),
        (vec!["--video", "x.gif", "--video-episodes", "5"], "the match has 2 games"),
        (vec!["--video", "x.gif", "--video-episodes", "0-100000000000"], "the match has 2 games"),
        (vec!["--video", "x.gif", "--video-episodes", "0,0,0"], "names game 0 more than once"),
    ] {
        let mut all = vec!["match", "--game", "sumo-ants", "--episodes", "2"];
        all.extend(args.iter().copied());
        let out = feint(&all, &[]);
        let t = text(&out);
        assert!(!out.status.success(), "{args:?}: {t}");
        assert!(t.contains(message), "{args:?}: {t}");
    }
}

#[test]
fn an_earlier_video_is_never_overwritten() {
    let dir = tmp("exists");
    std::fs::create_dir_all(&dir).unwrap();
    let earlier = dir.join("v-e0-tie.gif");
    std::fs::write(&earlier, b"an earlier video").unwrap();
    let out = film(&dir.join("v.gif"), &[]);
    let t = text(&out);
    assert!(!out.status.success() && t.contains("v-e0-tie.gif is already there"), "{t}");
    assert!(!t.contains("played"), "the games were played first: {t}");
    assert_eq!(std::fs::read(&earlier).unwrap(), b"an earlier video");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_binary_links_no_gl_library() {
    let Ok(out) = Command::new("ldd").arg(env!("CARGO_BIN_EXE_feint")).output() else {
        skip("FEINT_REQUIRE_LDD", "no ldd here");
        return;
    };
    let libs = String::from_utf8_lossy(&out.stdout);
    for gl in ["libEGL", "libGL", "libOSMesa", "libgbm"] {
        assert!(!libs.contains(gl), "feint links {gl}: {libs}");
    }
}

/// Under CI a missing part fails the test that needs it: this file's MP4
/// test, run as its own process without ffmpeg on its PATH and with
/// `CI=true` alone (no FEINT_REQUIRE_*), fails; without `CI` it skips.
#[test]
fn under_ci_a_missing_part_fails_instead_of_skipping() {
    let dir = tmp("ci-skip");
    std::fs::create_dir_all(&dir).unwrap();
    let run = |ci: Option<&str>| {
        let mut cmd = Command::new(std::env::current_exe().unwrap());
        cmd.args(["--exact", "mp4_goes_through_ffmpeg", "--nocapture"]).env("PATH", &dir);
        for var in ["CI", "FEINT_REQUIRE_FFMPEG", "FEINT_REQUIRE_RENDER"] {
            cmd.env_remove(var);
        }
        if let Some(v) = ci {
            cmd.env("CI", v);
        }
        cmd.output().unwrap()
    };
    let ci = run(Some("true"));
    assert!(!ci.status.success(), "CI=true: the test skipped: {}", text(&ci));
    assert!(text(&ci).contains("cannot skip: ffmpeg is not installed"), "{}", text(&ci));
    let local = run(None);
    assert!(local.status.success() && text(&local).contains("SKIPPED: ffmpeg is not installed"), "{}", text(&local));
    let _ = std::fs::remove_dir_all(&dir);
}
