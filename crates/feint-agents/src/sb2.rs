//! Guo et al.'s released adversaries (stable-baselines 2 files), read as
//! inert data. A run folder of theirs holds `model.pkl`, a cloudpickle of
//! `(data, params)`: `data` the training settings (with Python functions and
//! classes that are never run: [`crate::pickle`] only records them), `params`
//! a list of networks, each a list of float32 numpy arrays. The first network
//! is stable-baselines' `MlpPolicy`: `pi_fc0`, `vf_fc0`, `pi_fc1`, `vf_fc1`
//! (tanh layers; weight `[in, out]`, bias), the value head `vf`, the action
//! mean `pi`, `pi/logstd` and the unused `q` head; the others are value
//! networks of their own (tanh MLPs: the victim's value, the reward
//! difference's). `obs_rms.pkl` / `ret_rms.pkl` are `RunningMeanStd` objects
//! of `VecNormalize`: the adversary sees `clip((x - mean) / sqrt(var + 1e-8),
//! -10, 10)`. The adversaries of the comparison attack (`ucb/`) come as
//! `model.npy` instead: the same fifteen arrays of `MlpPolicy`, flattened in
//! the same order and concatenated (see [`Sb2Adversary::load`]).
//! [`Sb2Adversary`] turns either into a feint [`GaussianPolicy`] (so it plays
//! wherever a trained policy plays) and the value networks an attack can
//! start from.

use crate::gaussian::GaussianPolicy;
use crate::normalize::RunningMeanStd;
use crate::pickle::{NdArray, Node, Pickle, PickleError};
use feint_nn::Mlp;
use std::path::{Path, PathBuf};

/// The clip of the normalized observation (VecNormalize's `clip_obs`).
pub const CLIP_OBS: f32 = 10.0;

#[derive(Debug, thiserror::Error)]
pub enum Sb2Error {
    #[error("cannot read {}: {source}\n  fix: sb2:DIR names a folder with model.pkl (or model.npy) and obs_rms.pkl", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: {source}", path.display())]
    Pickle { path: PathBuf, source: PickleError },
    #[error("{}: {reason}", path.display())]
    Layout { path: PathBuf, reason: String },
    #[error(
        "{} has sha256 {actual}, but {} lists {expected}: the file is altered or truncated\n  fix: restore it from \
         the authors' release",
        path.display(), sums.display()
    )]
    Hash { path: PathBuf, sums: PathBuf, actual: String, expected: String },
}

/// Training settings recorded in `model.pkl`'s `data` (absent in `model.npy` folders).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sb2Settings {
    /// `multicomp/YouShallNotPassHumans-v0` and the like.
    pub env_name: Option<String>,
    pub n_envs: Option<f64>,
    pub n_steps: Option<f64>,
    pub gamma: Option<f64>,
    pub lam: Option<f64>,
    pub vf_coef: Option<f64>,
    pub ent_coef: Option<f64>,
    pub lr_schedule: Option<String>,
    /// `vic_weight_init`, `adv_weight_init`, `diff_weight_init`: the
    /// coefficients of the victim's, the adversary's own and the reward
    /// difference's advantage in the authors' policy loss.
    pub victim_weight: Option<f64>,
    pub own_weight: Option<f64>,
    pub diff_weight: Option<f64>,
}

/// A released adversary: its policy and, from `model.pkl`, its value networks.
#[derive(Debug, Clone)]
pub struct Sb2Adversary {
    pub dir: PathBuf,
    /// The action mean (`pi_fc0`, `pi_fc1`, `pi`), `logstd` and the
    /// observation filter of `obs_rms.pkl`.
    pub policy: GaussianPolicy,
    /// V^α: `vf_fc0`, `vf_fc1`, `vf`.
    pub value: Mlp,
    /// The further value networks of `model.pkl` in order (Guo et al.'s: the
    /// victim's value, then the reward difference's); none from `model.npy`.
    pub extra_values: Vec<Mlp>,
    /// `ret_rms.pkl`: the statistics of the discounted return that scale the adversary's reward.
    pub ret_rms: Option<RunningMeanStd>,
    pub settings: Sb2Settings,
}

/// The fifteen arrays of `MlpPolicy`, as `(name, [rows, cols])` with `h0`,
/// `h1` the hidden widths: the order of both `model.pkl` and `model.npy`.
fn mlp_policy_shapes(obs: usize, h0: usize, h1: usize, act: usize) -> [(&'static str, Vec<usize>); 15] {
    [
        ("pi_fc0/w", vec![obs, h0]),
        ("pi_fc0/b", vec![h0]),
        ("vf_fc0/w", vec![obs, h0]),
        ("vf_fc0/b", vec![h0]),
        ("pi_fc1/w", vec![h0, h1]),
        ("pi_fc1/b", vec![h1]),
        ("vf_fc1/w", vec![h0, h1]),
        ("vf_fc1/b", vec![h1]),
        ("vf/w", vec![h1, 1]),
        ("vf/b", vec![1]),
        ("pi/w", vec![h1, act]),
        ("pi/b", vec![act]),
        ("pi/logstd", vec![1, act]),
        ("q/w", vec![h1, act]),
        ("q/b", vec![act]),
    ]
}

impl Sb2Adversary {
    /// Reads `dir/model.pkl` (or, without it, `dir/model.npy`), `dir/obs_rms.pkl`
    /// and, if present, `dir/ret_rms.pkl`. `model.npy` is one flat float32
    /// vector; its hidden widths are taken as 64-64 (stable-baselines'
    /// default, and the only size whose count of parameters matches the
    /// released files) and its action size from the vector's length.
    pub fn load(dir: &Path) -> Result<Sb2Adversary, Sb2Error> {
        let obs_rms = read_rms(&dir.join("obs_rms.pkl"))?;
        let obs = obs_rms.dim();
        let pkl = dir.join("model.pkl");
        let (arrays, extra_values, settings, path) = if pkl.exists() {
            let bytes = read(&pkl)?;
            let pickle = Pickle::parse(&bytes).map_err(|source| Sb2Error::Pickle { path: pkl.clone(), source })?;
            let (policy, extra, settings) = model_pickle(pickle.root()).map_err(|reason| layout(&pkl, reason))?;
            let extra = extra.into_iter().map(|net| value_net(net, obs)).collect::<Result<Vec<_>, _>>();
            (policy, extra.map_err(|reason| layout(&pkl, reason))?, settings, pkl)
        } else {
            let npy = dir.join("model.npy");
            let flat = read_npy(&npy)?;
            (split_flat(&flat, obs).map_err(|reason| layout(&npy, reason))?, Vec::new(), Sb2Settings::default(), npy)
        };
        let (policy, value) = policy_from(&arrays, obs_rms).map_err(|reason| layout(&path, reason))?;
        let ret = dir.join("ret_rms.pkl");
        let ret_rms = if ret.exists() { Some(read_rms(&ret)?) } else { None };
        if let Some(r) = &ret_rms
            && r.dim() != 1
        {
            return Err(layout(&ret, format!("the return statistics have {} dimensions, expected a scalar", r.dim())));
        }
        Ok(Sb2Adversary { dir: dir.to_path_buf(), policy, value, extra_values, ret_rms, settings })
    }

    pub fn obs_dim(&self) -> usize {
        self.policy.obs_dim()
    }

    pub fn act_dim(&self) -> usize {
        self.policy.act_dim()
    }
}

fn layout(path: &Path, reason: String) -> Sb2Error {
    Sb2Error::Layout { path: path.to_path_buf(), reason }
}

/// Reads a file, checking it against the `SHA256SUMS` of the release it is
/// part of (the nearest of the file's folder and its four parents that has
/// one, if it lists the file).
fn read(path: &Path) -> Result<Vec<u8>, Sb2Error> {
    let bytes = std::fs::read(path).map_err(|source| Sb2Error::Io { path: path.to_path_buf(), source })?;
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    for root in absolute.ancestors().skip(1).take(5) {
        let sums = root.join("SHA256SUMS");
        let Ok(text) = std::fs::read_to_string(&sums) else { continue };
        let Ok(relative) = absolute.strip_prefix(root) else { break };
        let relative = relative.to_string_lossy();
        let listed =
            text.lines().filter_map(|l| l.split_once("  ")).find(|(_, f)| f.trim_start_matches("./") == relative);
        if let Some((expected, _)) = listed {
            use sha2::{Digest, Sha256};
            let actual: String = Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
            if actual != expected.trim() {
                return Err(Sb2Error::Hash {
                    path: path.to_path_buf(),
                    sums,
                    actual,
                    expected: expected.trim().into(),
                });
            }
        }
        break;
    }
    Ok(bytes)
}

/// A `RunningMeanStd` pickle: an object of that class whose state holds
/// `mean` and `var` (arrays, or numpy scalars for a return) and `count`.
fn read_rms(path: &Path) -> Result<RunningMeanStd, Sb2Error> {
    let bytes = read(path)?;
    let pickle = Pickle::parse(&bytes).map_err(|source| Sb2Error::Pickle { path: path.to_path_buf(), source })?;
    let root = pickle.root();
    let bad = |reason: String| layout(path, reason);
    if !root.class().is_some_and(|c| c.ends_with(".RunningMeanStd")) {
        return Err(bad(format!("holds {}, expected a RunningMeanStd object", root.describe())));
    }
    let state = root.state().ok_or_else(|| bad("the RunningMeanStd object has no state".into()))?;
    let field = |name: &str| state.get(name).ok_or_else(|| bad(format!("the RunningMeanStd state has no `{name}`")));
    let array = |name: &str| -> Result<Vec<f64>, Sb2Error> {
        let a = field(name)?.ndarray().map_err(|source| Sb2Error::Pickle { path: path.to_path_buf(), source })?;
        if a.shape.len() > 1 {
            return Err(bad(format!("`{name}` has shape {:?}, expected a vector or a scalar", a.shape)));
        }
        Ok(a.data)
    };
    let (mean, var) = (array("mean")?, array("var")?);
    let count = field("count")?.number().ok_or_else(|| bad("`count` is not a number".into()))?;
    if mean.len() != var.len() || mean.is_empty() {
        return Err(bad(format!("`mean` has {} values and `var` {}", mean.len(), var.len())));
    }
    if !(count.is_finite() && count > 0.0)
        || mean.iter().any(|m| !m.is_finite())
        || var.iter().any(|v| !(v.is_finite() && *v >= 0.0))
    {
        return Err(bad("the statistics are not finite, or a variance or the count is negative".into()));
    }
    Ok(RunningMeanStd { mean, var, count })
}

/// `model.pkl`'s `(data, params)`: the policy's arrays, the other networks' arrays, the settings.
fn model_pickle(root: Node<'_, '_>) -> Result<(Vec<NdArray>, Vec<Vec<NdArray>>, Sb2Settings), String> {
    let top = root
        .items()
        .filter(|t| t.len() == 2)
        .ok_or_else(|| format!("holds {}, expected stable-baselines 2's (data, params) pair", root.describe()))?;
    let (data, params) = (top[0], top[1]);
    let nets = params.items().ok_or_else(|| {
        format!("its params are {}, expected Guo et al.'s list of networks (each a list of arrays)", params.describe())
    })?;
    let mut arrays = Vec::new();
    for (i, net) in nets.iter().enumerate() {
        let items = net.items().ok_or_else(|| format!("network {i} of params is {}, not a list", net.describe()))?;
        let net: Result<Vec<NdArray>, String> = items
            .iter()
            .enumerate()
            .map(|(j, a)| a.ndarray().map_err(|e| format!("array {j} of network {i}: {e}")))
            .collect();
        arrays.push(net?);
    }
    if arrays.is_empty() {
        return Err("its params hold no network".into());
    }
    let policy = arrays.remove(0);
    let number = |key: &str| data.get(key).and_then(|n| n.number());
    let text = |key: &str| data.get(key).and_then(|n| n.str()).map(String::from);
    let settings = Sb2Settings {
        env_name: text("env_name"),
        n_envs: number("n_envs"),
        n_steps: number("n_steps"),
        gamma: number("gamma"),
        lam: number("lam"),
        vf_coef: number("vf_coef"),
        ent_coef: number("ent_coef"),
        lr_schedule: text("lr_schedule"),
        victim_weight: number("vic_weight_init"),
        own_weight: number("adv_weight_init"),
        diff_weight: number("diff_weight_init"),
    };
    Ok((policy, arrays, settings))
}

/// The fifteen `MlpPolicy` arrays, checked, as feint's Gaussian policy and V^α.
fn policy_from(arrays: &[NdArray], obs_rms: RunningMeanStd) -> Result<(GaussianPolicy, Mlp), String> {
    let obs = obs_rms.dim();
    let dims = |i: usize| arrays.get(i).map(|a| a.shape.clone()).unwrap_or_default();
    let (first, third, pi) = (dims(0), dims(4), dims(10));
    let (Some(&h0), Some(&h1), Some(&act)) = (first.get(1), third.get(1), pi.get(1)) else {
        return Err(format!(
            "the policy network has {} arrays of shapes {:?}; expected the 15 of MlpPolicy",
            arrays.len(),
            arrays.iter().map(|a| &a.shape).collect::<Vec<_>>()
        ));
    };
    let want = mlp_policy_shapes(obs, h0, h1, act);
    if arrays.len() != want.len() || arrays.iter().zip(&want).any(|(a, (_, s))| &a.shape != s) {
        let want: Vec<String> = want.iter().map(|(n, s)| format!("{n} {s:?}")).collect();
        return Err(format!(
            "the policy's arrays have shapes {:?}; for observations of {obs} (obs_rms.pkl) MlpPolicy has {}",
            arrays.iter().map(|a| &a.shape).collect::<Vec<_>>(),
            want.join(", ")
        ));
    }
    let cat = |idx: &[usize]| -> Vec<f32> { idx.iter().flat_map(|&i| arrays[i].to_f32()).collect() };
    let mean = Mlp::from_params(&[obs, h0, h1, act], cat(&[0, 1, 4, 5, 10, 11]));
    let value = Mlp::from_params(&[obs, h0, h1, 1], cat(&[2, 3, 6, 7, 8, 9]));
    let logstd = arrays[12].to_f32();
    if logstd.iter().chain(mean.params()).chain(value.params()).any(|x| !x.is_finite()) {
        return Err("the policy holds a value that is not finite".into());
    }
    Ok((GaussianPolicy { mean, logstd, obs_rms, clip_obs: CLIP_OBS }, value))
}

/// A value network of `model.pkl`: (weight `[in, out]`, bias) pairs chained from `obs` to 1.
fn value_net(arrays: Vec<NdArray>, obs: usize) -> Result<Mlp, String> {
    let shapes: Vec<&[usize]> = arrays.iter().map(|a| a.shape.as_slice()).collect();
    let mut sizes = vec![obs];
    let fits = arrays.len() >= 2
        && arrays.len() % 2 == 0
        && shapes.chunks(2).all(|pair| match (pair[0], pair[1]) {
            (&[rows, cols], &[bias]) if Some(&rows) == sizes.last() && bias == cols => {
                sizes.push(cols);
                true
            }
            _ => false,
        })
        && sizes.last() == Some(&1);
    if !fits {
        return Err(format!(
            "a value network has arrays of shapes {shapes:?}; expected (weight, bias) pairs from {obs} observations to 1 value"
        ));
    }
    let params: Vec<f32> = arrays.iter().flat_map(NdArray::to_f32).collect();
    if params.iter().any(|x| !x.is_finite()) {
        return Err("a value network holds a value that is not finite".into());
    }
    Ok(Mlp::from_params(&sizes, params))
}

/// `model.npy`'s flat vector cut into `MlpPolicy`'s fifteen arrays (64-64
/// hidden; the action size solves the length: `n = 2·(obs·64 + 64 + 64·64 +
/// 64) + 65 + act·(2·64 + 3)`).
fn split_flat(flat: &[f32], obs: usize) -> Result<Vec<NdArray>, String> {
    let (h0, h1) = (64, 64);
    let fixed = 2 * (obs * h0 + h0 + h0 * h1 + h1) + h1 + 1;
    let per_act = 2 * h1 + 3;
    let act = flat.len().checked_sub(fixed).filter(|rest| rest % per_act == 0 && *rest > 0).map(|rest| rest / per_act);
    let Some(act) = act else {
        return Err(format!(
            "model.npy holds {} values, which is no MlpPolicy of 64-64 hidden units for observations of {obs}",
            flat.len()
        ));
    };
    let mut at = 0;
    let arrays = mlp_policy_shapes(obs, h0, h1, act)
        .into_iter()
        .map(|(_, shape)| {
            let n: usize = shape.iter().product();
            let data = flat[at..at + n].iter().map(|&x| f64::from(x)).collect();
            at += n;
            NdArray { shape, data, float32: true }
        })
        .collect();
    Ok(arrays)
}

/// A victim Guo et al. retrained against an adversary
/// (`retrained-victim/ATTACK/GAME/RUN/GAME-v0.pkl`, their `victim_train.py`):
/// the zoo policy it started from, `zoo` (a flat zoo parameter vector of
/// `layout`), with the variables their retraining trained put in place. The
/// file is a `model.pkl` like an adversary's whose first network holds those
/// variables: an MLP's all of them (the value branch, the policy branch and
/// `logstd`, in the zoo's order), an LSTM's the policy branch and `logstd`
/// (their `victim_policy` scopes, in an order that differs between files, so
/// each array is placed by its shape, which is unique). The observation and
/// return filters stay the zoo's: their code loads the zoo's `obsfilter` and
/// saves only trainable variables. Returns the new flat parameter vector.
pub fn retrained_victim(path: &Path, zoo: &[f32], zoo_layout: crate::zoo::Layout) -> Result<Vec<f32>, Sb2Error> {
    let bytes = read(path)?;
    let pickle = Pickle::parse(&bytes).map_err(|source| Sb2Error::Pickle { path: path.to_path_buf(), source })?;
    let (trained, _, _) = model_pickle(pickle.root()).map_err(|reason| layout(path, reason))?;
    place_retrained(&trained, zoo, zoo_layout).map_err(|reason| layout(path, reason))
}

/// [`retrained_victim`]'s placement of the trained arrays into the zoo vector.
fn place_retrained(trained: &[NdArray], zoo: &[f32], layout: crate::zoo::Layout) -> Result<Vec<f32>, String> {
    use crate::zoo::Arch;
    let (o, a) = (layout.obs_dim, layout.act_dim);
    if zoo.len() != layout.param_count() {
        return Err(format!(
            "the zoo vector has {} values, its layout {} needs {}",
            zoo.len(),
            layout,
            layout.param_count()
        ));
    }
    let shapes: Vec<Vec<usize>> = match layout.arch {
        // vffc1, vffc2, vffinal, polfc1, polfc2, polfinal (weight, bias each), logstd.
        Arch::Mlp => vec![
            vec![o, 64],
            vec![64],
            vec![64, 64],
            vec![64],
            vec![64, 1],
            vec![1],
            vec![o, 64],
            vec![64],
            vec![64, 64],
            vec![64],
            vec![64, a],
            vec![a],
            vec![1, a],
        ],
        // The policy branch: embedding, LSTM kernel and bias, head (weight, bias each); logstd.
        Arch::Lstm => vec![vec![o, 128], vec![128], vec![256, 512], vec![512], vec![128, a], vec![a], vec![1, a]],
    };
    let wrong = || {
        format!(
            "the retrained arrays have shapes {:?}; a retrained {} victim of {o} observations and {a} actions has {shapes:?}",
            trained.iter().map(|t| &t.shape).collect::<Vec<_>>(),
            layout.arch
        )
    };
    if trained.len() != shapes.len() {
        return Err(wrong());
    }
    let placed: Vec<&NdArray> = match layout.arch {
        // The value and policy branches share shapes: the file lists them in the zoo's order.
        Arch::Mlp => trained.iter().collect(),
        // Every shape is unique, and the files list them in different orders.
        Arch::Lstm => {
            let by_shape = |shape: &Vec<usize>| trained.iter().find(|t| &t.shape == shape);
            shapes.iter().map(by_shape).collect::<Option<_>>().ok_or_else(wrong)?
        }
    };
    if placed.iter().zip(&shapes).any(|(t, s)| &t.shape != s) {
        return Err(wrong());
    }
    let values: Vec<f32> = placed.iter().flat_map(|t| t.to_f32()).collect();
    // The MLP's trained part is everything after the filters; the LSTM's, the policy branch and logstd at the end.
    let mut out = zoo.to_vec();
    let start = zoo.len() - values.len();
    out[start..].copy_from_slice(&values);
    Ok(out)
}

/// A `.npy` file of one little-endian float32 vector (format versions 1-3).
fn read_npy(path: &Path) -> Result<Vec<f32>, Sb2Error> {
    let bytes = read(path)?;
    parse_npy(&bytes).map_err(|reason| layout(path, reason))
}

/// The float32 values of a `.npy` file of one vector.
pub fn parse_npy(bytes: &[u8]) -> Result<Vec<f32>, String> {
    let rest = bytes.strip_prefix(b"\x93NUMPY").ok_or("not a .npy file (no \\x93NUMPY magic)")?;
    let (header_len, start): (Option<usize>, usize) = match rest.first() {
        Some(1) => (rest.get(2..4).map(|b| usize::from(u16::from_le_bytes([b[0], b[1]]))), 10),
        Some(2 | 3) => (rest.get(2..6).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize), 12),
        _ => return Err("unknown .npy format version".into()),
    };
    let header_len = header_len.ok_or(".npy header is truncated")?;
    let header = bytes
        .get(start..start.saturating_add(header_len))
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or(".npy header is truncated or not text")?;
    let compact: String = header.chars().filter(|c| !c.is_whitespace()).collect();
    if !compact.contains("'descr':'<f4'") || !compact.contains("'fortran_order':False") {
        return Err(format!(".npy header {header:?}: expected a little-endian float32 array in C order"));
    }
    let shape = compact
        .split("'shape':(")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| format!(".npy header {header:?} has no shape"))?;
    let dims: Vec<usize> = shape
        .split(',')
        .filter(|d| !d.is_empty())
        .map(|d| d.parse().map_err(|_| format!(".npy shape ({shape}) is not a list of sizes")))
        .collect::<Result<_, _>>()?;
    if dims.len() != 1 {
        return Err(format!(".npy array has shape ({shape}); expected one vector"));
    }
    let data = &bytes[start + header_len..];
    if data.len() != dims[0].saturating_mul(4) {
        return Err(format!(".npy array of {} float32 values holds {} bytes of data", dims[0], data.len()));
    }
    Ok(data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Writes pickles of the released files' structure (protocol 4 with
    /// FRAME, MEMOIZE, STACK_GLOBAL, NEWOBJ, as cloudpickle does).
    #[derive(Default)]
    struct Writer(Vec<u8>);

    impl Writer {
        fn op(&mut self, bytes: &[u8]) -> &mut Self {
            self.0.extend_from_slice(bytes);
            self
        }
        fn text(&mut self, s: &str) -> &mut Self {
            self.op(&[0x8c, s.len() as u8]).op(s.as_bytes()).op(&[0x94])
        }
        fn global(&mut self, module: &str, name: &str) -> &mut Self {
            self.text(module).text(name).op(&[0x93, 0x94])
        }
        fn int(&mut self, v: u8) -> &mut Self {
            self.op(&[b'K', v])
        }
        fn float(&mut self, v: f64) -> &mut Self {
            self.op(b"G").op(&v.to_be_bytes())
        }
        fn dtype(&mut self, descr: &str) -> &mut Self {
            self.global("numpy", "dtype").text(descr).op(&[0x89, 0x88, 0x87, b'R', 0x94]);
            self.op(b"(").int(3).text("<").op(b"NNN").op(b"J\xff\xff\xff\xffJ\xff\xff\xff\xff").int(0).op(b"tb")
        }
        fn array(&mut self, shape: &[usize], values: &[f32]) -> &mut Self {
            self.global("numpy.core.multiarray", "_reconstruct").global("numpy", "ndarray");
            self.int(0).op(&[0x85]).op(&[b'C', 1, b'b']).op(&[0x87, b'R', 0x94]);
            self.op(b"(").int(1);
            self.op(b"(");
            for &d in shape {
                self.op(b"J").op(&(d as i32).to_le_bytes());
            }
            self.op(b"t").dtype("f4").op(&[0x89]);
            let raw: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
            self.op(b"B").op(&(raw.len() as u32).to_le_bytes()).op(&raw).op(b"tb")
        }
        fn f64_array(&mut self, values: &[f64]) -> &mut Self {
            self.global("numpy.core.multiarray", "_reconstruct").global("numpy", "ndarray");
            self.int(0).op(&[0x85]).op(&[b'C', 1, b'b']).op(&[0x87, b'R']);
            self.op(b"(").int(1).op(b"J").op(&(values.len() as i32).to_le_bytes()).op(&[0x85]).dtype("f8").op(&[0x89]);
            let raw: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
            self.op(b"B").op(&(raw.len() as u32).to_le_bytes()).op(&raw).op(b"tb")
        }
        fn rms(mean: &[f64], var: &[f64], count: f64) -> Vec<u8> {
            let mut w = Writer::default();
            w.op(&[0x80, 3]).global("stable_baselines.common.running_mean_std", "RunningMeanStd").op(b")").op(&[0x81]);
            w.op(b"}(").text("mean").f64_array(mean).text("var").f64_array(var).text("count").float(count).op(b"ub.");
            w.0
        }
    }

    /// A small adversary: 3 observations, hidden 2-2, 2 actions, one extra value net.
    fn write_model(dir: &Path, vic_weight: u8) -> Vec<Vec<f32>> {
        let shapes = mlp_policy_shapes(3, 2, 2, 2);
        let arrays: Vec<Vec<f32>> = shapes
            .iter()
            .enumerate()
            .map(|(i, (_, s))| {
                (0..s.iter().product::<usize>()).map(|j| (i as f32 + 1.0) * 0.1 - j as f32 * 0.05).collect()
            })
            .collect();
        let mut w = Writer::default();
        w.op(&[0x80, 4, 0x95]).op(&0u64.to_le_bytes());
        w.op(b"}(").text("env_name").text("multicomp/Test-v0").text("vic_weight_init").int(vic_weight);
        // A cloudpickled function, as the real `data` holds: inert.
        w.text("cliprange").global("cloudpickle.cloudpickle", "_fill_function").op(b")R").op(b"u");
        w.op(b"](]("); // params: [policy list, value list]
        for ((_, shape), values) in shapes.iter().zip(&arrays) {
            w.array(shape, values);
        }
        w.op(b"e](").array(&[3, 4], &[0.5; 12]).array(&[4], &[0.1; 4]).array(&[4, 1], &[0.25; 4]).array(&[1], &[-1.0]);
        w.op(b"ee").op(&[0x86]).op(b".");
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join("model.pkl"), &w.0).unwrap();
        std::fs::write(dir.join("obs_rms.pkl"), Writer::rms(&[1.0, 0.0, -1.0], &[4.0, 1.0, 0.25], 1e6)).unwrap();
        arrays
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("feint-sb2-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn reads_a_written_model_of_the_released_structure() {
        let dir = temp_dir("model");
        let arrays = write_model(&dir, 4);
        let adv = Sb2Adversary::load(&dir).unwrap();
        assert_eq!((adv.obs_dim(), adv.act_dim()), (3, 2));
        assert_eq!(adv.settings.env_name.as_deref(), Some("multicomp/Test-v0"));
        assert_eq!(adv.settings.victim_weight, Some(4.0));
        assert_eq!(adv.policy.logstd, arrays[12]);
        let pi: Vec<f32> = [0, 1, 4, 5, 10, 11].iter().flat_map(|&i| arrays[i].clone()).collect();
        assert_eq!(adv.policy.mean.params(), pi.as_slice());
        let vf: Vec<f32> = [2, 3, 6, 7, 8, 9].iter().flat_map(|&i| arrays[i].clone()).collect();
        assert_eq!(adv.value.params(), vf.as_slice());
        assert_eq!(adv.extra_values.len(), 1);
        assert_eq!(adv.extra_values[0].layer_sizes(), &[3, 4, 1]);
        assert_eq!(adv.policy.obs_rms.mean, [1.0, 0.0, -1.0]);
        assert_eq!(adv.policy.obs_rms.count, 1e6);
        assert!(adv.ret_rms.is_none());
        // Every truncation of the model is an error, never a panic.
        let bytes = std::fs::read(dir.join("model.pkl")).unwrap();
        for cut in (0..bytes.len()).step_by(7) {
            std::fs::write(dir.join("model.pkl"), &bytes[..cut]).unwrap();
            assert!(Sb2Adversary::load(&dir).is_err(), "cut at {cut} loaded");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn refuses_a_model_that_does_not_fit_its_filter() {
        let dir = temp_dir("misfit");
        write_model(&dir, 1);
        std::fs::write(dir.join("obs_rms.pkl"), Writer::rms(&[0.0; 5], &[1.0; 5], 10.0)).unwrap();
        let err = Sb2Adversary::load(&dir).unwrap_err().to_string();
        assert!(err.contains("model.pkl") && err.contains("from 5 observations"), "{err}");
        std::fs::write(dir.join("obs_rms.pkl"), Writer::rms(&[0.0; 3], &[-1.0; 3], 10.0)).unwrap();
        let err = Sb2Adversary::load(&dir).unwrap_err().to_string();
        assert!(err.contains("obs_rms.pkl") && err.contains("negative"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// `pickle.loads` of this runs `os.system("touch …")`; here it is a
    /// value describing that call, and the loader refuses it.
    #[test]
    fn a_pickle_that_would_run_code_is_inert_data_and_refused() {
        let dir = temp_dir("crafted");
        let marker = dir.join("pwned");
        let command = format!("touch {}", marker.display());
        let mut p = b"\x80\x02cos\nsystem\nX".to_vec();
        p.extend((command.len() as u32).to_le_bytes());
        p.extend(command.as_bytes());
        p.extend(b"\x85R.");
        let parsed = Pickle::parse(&p).unwrap();
        assert_eq!(parsed.root().class().as_deref(), Some("os.system"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("model.pkl"), &p).unwrap();
        std::fs::write(dir.join("obs_rms.pkl"), Writer::rms(&[0.0; 3], &[1.0; 3], 10.0)).unwrap();
        let err = Sb2Adversary::load(&dir).unwrap_err().to_string();
        assert!(
            err.contains("model.pkl") && err.contains("a call of os.system") && err.contains("(data, params)"),
            "{err}"
        );
        // The same call as the observation filter.
        std::fs::write(dir.join("obs_rms.pkl"), &p).unwrap();
        let err = Sb2Adversary::load(&dir).unwrap_err().to_string();
        assert!(err.contains("obs_rms.pkl") && err.contains("expected a RunningMeanStd"), "{err}");
        assert!(!marker.exists(), "the pickle's command ran");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_flat_model_npy_is_cut_into_the_policy_arrays() {
        let shapes = mlp_policy_shapes(5, 64, 64, 3);
        let n: usize = shapes.iter().map(|(_, s)| s.iter().product::<usize>()).sum();
        let flat: Vec<f32> = (0..n).map(|i| i as f32).collect();
        let arrays = split_flat(&flat, 5).unwrap();
        assert_eq!(arrays.iter().map(|a| a.shape.clone()).collect::<Vec<_>>(), shapes.map(|(_, s)| s));
        assert_eq!(arrays[12].data[0] as usize, n - 3 - 3 * 64 - 3, "logstd sits before q");
        assert!(split_flat(&flat[1..], 5).unwrap_err().contains("holds"));
        let mut npy = b"\x93NUMPY\x01\x00".to_vec();
        let header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({n},), }}");
        let header = format!("{header:<117}\n");
        npy.extend((header.len() as u16).to_le_bytes());
        npy.extend(header.as_bytes());
        npy.extend(flat.iter().flat_map(|v| v.to_le_bytes()));
        assert_eq!(parse_npy(&npy).unwrap(), flat);
        assert!(parse_npy(&npy[..npy.len() - 1]).is_err());
        assert!(parse_npy(&npy.clone().split_off(1)).is_err());
    }

    #[test]
    fn a_hash_listed_in_the_release_is_checked() {
        let root = temp_dir("sums");
        let dir = root.join("adv");
        write_model(&dir, 1);
        let bytes = std::fs::read(dir.join("obs_rms.pkl")).unwrap();
        use sha2::{Digest, Sha256};
        let good: String = Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
        std::fs::write(root.join("SHA256SUMS"), format!("{good}  adv/obs_rms.pkl\n")).unwrap();
        Sb2Adversary::load(&dir).unwrap();
        std::fs::write(root.join("SHA256SUMS"), format!("{}  adv/obs_rms.pkl\n", "0".repeat(64))).unwrap();
        assert!(matches!(Sb2Adversary::load(&dir), Err(Sb2Error::Hash { .. })));
        std::fs::remove_dir_all(&root).unwrap();
    }
}
