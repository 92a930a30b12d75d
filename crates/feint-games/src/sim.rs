//! The physics layer: loads a shipped gym_compete scene into MuJoCo 3.17 with
//! the fixes that keep the zoo policies working (the two textual XML edits and
//! the legacy capsule inertia of MuJoCo <= 2.1.1), finds each agent's bodies,
//! joints, actuators and geoms by their `agent0/` / `agent1/` prefix, and steps
//! the simulation exactly as gym_compete did (frame skip 5, then
//! `mj_rnePostConstraint` so `cfrc_ext` is filled).

use feint_assets::{AssetError, Assets};
use mujoco_rs::mujoco_c::{mj_deleteData, mj_makeData, mj_setConst, mjModel, mju_eig3};
use mujoco_rs::prelude::*;
use std::collections::HashMap;
use std::ops::Range;
use std::sync::Arc;

/// Directory of the scene files inside the asset root.
pub const SCENE_DIR: &str = "gym-compete/gym_compete/new_envs/assets";
/// MuJoCo substeps per env step.
pub const FRAME_SKIP: usize = 5;
/// Density MuJoCo assumes when a geom names none.
const DEFAULT_DENSITY: f64 = 1000.0;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Asset(#[from] AssetError),
    #[error("MuJoCo could not compile scene {scene}: {reason}")]
    Compile { scene: String, reason: String },
    #[error("scene {scene} is not a two-agent scene as feint expects: {reason}")]
    Layout { scene: String, reason: String },
}

/// Where one agent's pieces sit in the model.
#[derive(Debug, Clone)]
pub struct AgentLayout {
    /// Body ids, in model order (13 for humanoid and ant).
    pub bodies: Vec<usize>,
    /// The root body (torso).
    pub torso: usize,
    pub qpos: Range<usize>,
    pub qvel: Range<usize>,
    pub ctrl: Range<usize>,
    /// Geom ids of the agent's bodies.
    pub geoms: Vec<usize>,
    /// Total (legacy) mass.
    pub mass: f64,
}

/// A compiled scene, ready to be cloned into many simulations.
pub struct Scene {
    pub name: String,
    pub model: Arc<MjModel>,
    pub agents: [AgentLayout; 2],
    pub physics: Physics,
}

/// How the scenes are simulated. `Faithful` keeps the competition's settings
/// (RK4, PGS, 1000 iterations); `Fast` switches only the integrator and the
/// solver (Euler, Newton with [`Physics::FAST_ITERATIONS`]) and keeps the
/// timestep, frame skip, inertia, observations and rules.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Physics {
    #[default]
    Faithful,
    Fast,
}

impl Physics {
    /// Newton iterations of the fast profile (chosen by measurement; see
    /// docs/results/measurements.md).
    pub const FAST_ITERATIONS: i32 = 20;

    pub fn name(self) -> &'static str {
        match self {
            Physics::Faithful => "faithful",
            Physics::Fast => "fast",
        }
    }

    fn apply(self, model: &mut MjModel) {
        if self == Physics::Fast {
            let opt = model.opt_mut();
            opt.integrator = mujoco_rs::mujoco_c::mjtIntegrator::mjINT_EULER as i32;
            opt.solver = mujoco_rs::mujoco_c::mjtSolver::mjSOL_NEWTON as i32;
            opt.iterations = Physics::FAST_ITERATIONS;
        }
    }
}

impl std::fmt::Display for Physics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Physics {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "faithful" => Ok(Physics::Faithful),
            "fast" => Ok(Physics::Fast),
            _ => Err(format!(
                "unknown physics profile `{s}`; use faithful (RK4 + PGS, the default) or fast (Euler + Newton)"
            )),
        }
    }
}

/// The two textual edits that let MuJoCo 3.x load the 2017 scene files.
pub fn fix_scene_xml(xml: &str) -> String {
    let mut out = xml.replace(r#"conaffinity="0xffffffff""#, r#"conaffinity="1""#);
    while let Some(start) = out.find("<quality numarrows") {
        let end = out[start..].find("/>").map(|e| start + e + 2).unwrap_or(out.len());
        out.replace_range(start..end, "");
    }
    out
}

impl Scene {
    /// Loads, fixes and compiles `world_*.xml` from the asset root, simulated
    /// with the `physics` profile.
    pub fn load(assets: &Assets, file: &str, physics: Physics) -> Result<Scene, SimError> {
        let xml = fix_scene_xml(&assets.read_text(&format!("{SCENE_DIR}/{file}"))?);
        let mut model = MjModel::from_xml_string(&xml)
            .map_err(|e| SimError::Compile { scene: file.to_string(), reason: e.to_string() })?;
        let layout_err = |reason: String| SimError::Layout { scene: file.to_string(), reason };
        let agents = [0, 1].map(|i| agent_layout(&model, i));
        let [a0, a1] = agents;
        let mut agents = [a0.map_err(layout_err)?, a1.map_err(layout_err)?];
        let geom_mass = geom_mass_specs(&xml).map_err(layout_err)?;
        apply_legacy_inertia(&mut model, &agents, &geom_mass).map_err(layout_err)?;
        for a in &mut agents {
            a.mass = a.bodies.iter().map(|&b| model.body_mass()[b]).sum();
        }
        physics.apply(&mut model);
        Ok(Scene { name: file.to_string(), model: Arc::new(model), agents, physics })
    }
}

fn agent_layout(model: &MjModel, agent: usize) -> Result<AgentLayout, String> {
    let prefix = format!("agent{agent}/");
    let named = |obj: MjtObjBase, n: usize| -> Vec<usize> {
        (0..n).filter(|&i| model.id_to_name(obj, i).is_some_and(|s| s.starts_with(&prefix))).collect()
    };
    let m = model.ffi();
    let bodies = named(MjtObjBase::mjOBJ_BODY, m.nbody as usize);
    let joints = named(MjtObjBase::mjOBJ_JOINT, m.njnt as usize);
    // Actuators belong to the agent whose joint they drive (the ant scene leaves them unnamed).
    let trnid = model.actuator_trnid();
    let actuators: Vec<usize> = (0..m.nu as usize).filter(|&u| joints.contains(&(trnid[u][0] as usize))).collect();
    let (Some(&torso), Some(&j0), Some(&jn)) = (bodies.first(), joints.first(), joints.last()) else {
        return Err(format!("no bodies or joints named {prefix}*"));
    };
    let jnt_qposadr = model.jnt_qposadr();
    let jnt_dofadr = model.jnt_dofadr();
    let qpos_end = if jn + 1 < m.njnt as usize { jnt_qposadr[jn + 1] as usize } else { m.nq as usize };
    let qvel_end = if jn + 1 < m.njnt as usize { jnt_dofadr[jn + 1] as usize } else { m.nv as usize };
    let contiguous = |v: &[usize]| v.windows(2).all(|w| w[1] == w[0] + 1);
    if !contiguous(&actuators) || actuators.is_empty() {
        return Err(format!("actuators of {prefix} are not one contiguous block"));
    }
    let geom_bodyid = model.geom_bodyid();
    let geoms = (0..m.ngeom as usize).filter(|&g| bodies.contains(&(geom_bodyid[g] as usize))).collect();
    Ok(AgentLayout {
        torso,
        qpos: jnt_qposadr[j0] as usize..qpos_end,
        qvel: jnt_dofadr[j0] as usize..qvel_end,
        ctrl: actuators[0]..actuators[actuators.len() - 1] + 1,
        bodies,
        geoms,
        mass: 0.0,
    })
}

/// What the XML says of a geom's mass: an explicit mass, or the density to use.
#[derive(Debug, Clone, Copy, PartialEq)]
enum MassSpec {
    Mass(f64),
    Density(f64),
}

/// Resolves every named geom's `mass` / `density`, following default classes.
fn geom_mass_specs(xml: &str) -> Result<HashMap<String, MassSpec>, String> {
    let doc = roxmltree::Document::parse(xml).map_err(|e| e.to_string())?;
    let num = |s: &str| s.trim().parse::<f64>().map_err(|e| format!("bad number {s:?}: {e}"));
    // (mass, density) set by each default class, inherited down the tree.
    let mut classes: HashMap<String, (Option<f64>, Option<f64>)> = HashMap::new();
    fn walk_defaults(
        node: roxmltree::Node,
        inherited: (Option<f64>, Option<f64>),
        classes: &mut HashMap<String, (Option<f64>, Option<f64>)>,
        num: &dyn Fn(&str) -> Result<f64, String>,
    ) -> Result<(), String> {
        let mut own = inherited;
        if let Some(g) = node.children().find(|c| c.has_tag_name("geom")) {
            if let Some(m) = g.attribute("mass") {
                own.0 = Some(num(m)?);
            }
            if let Some(d) = g.attribute("density") {
                own.1 = Some(num(d)?);
            }
        }
        classes.insert(node.attribute("class").unwrap_or("main").to_string(), own);
        for child in node.children().filter(|c| c.has_tag_name("default")) {
            walk_defaults(child, own, classes, num)?;
        }
        Ok(())
    }
    for top in doc.root_element().children().filter(|c| c.has_tag_name("default")) {
        walk_defaults(top, (None, None), &mut classes, &num)?;
    }
    let mut out = HashMap::new();
    for g in doc.descendants().filter(|n| n.has_tag_name("geom") && n.ancestors().any(|a| a.has_tag_name("worldbody")))
    {
        let Some(name) = g.attribute("name") else { continue };
        let class = g.attribute("class").unwrap_or("main");
        let (cm, cd) = classes.get(class).copied().unwrap_or((None, None));
        let mass = g.attribute("mass").map(num).transpose()?.or(cm);
        let density = g.attribute("density").map(num).transpose()?.or(cd).unwrap_or(DEFAULT_DENSITY);
        out.insert(name.to_string(), mass.map_or(MassSpec::Density(density), MassSpec::Mass));
    }
    Ok(out)
}

/// Mass and principal inertia (about the geom's frame axes) of one geom, with
/// capsules computed as MuJoCo <= 2.1.1 did: a cylinder of length L + r.
fn legacy_geom_inertia(kind: MjtGeom, size: [f64; 3], spec: MassSpec) -> Result<(f64, [f64; 3]), String> {
    use std::f64::consts::PI;
    let unit = |density: f64| -> Result<(f64, [f64; 3]), String> {
        Ok(match kind {
            MjtGeom::mjGEOM_SPHERE => {
                let r = size[0];
                let m = density * 4.0 / 3.0 * PI * r.powi(3);
                (m, [0.4 * m * r * r; 3])
            }
            MjtGeom::mjGEOM_CAPSULE | MjtGeom::mjGEOM_CYLINDER => {
                let (r, full) = (size[0], 2.0 * size[1]);
                let len = if kind == MjtGeom::mjGEOM_CAPSULE { full + r } else { full };
                let m = density * PI * r * r * len;
                let perp = m * (3.0 * r * r + len * len) / 12.0;
                (m, [perp, perp, m * r * r / 2.0])
            }
            MjtGeom::mjGEOM_BOX => {
                let [x, y, z] = size;
                let m = density * 8.0 * x * y * z;
                (m, [m * (y * y + z * z) / 3.0, m * (x * x + z * z) / 3.0, m * (x * x + y * y) / 3.0])
            }
            other => return Err(format!("agent geom of type {other:?} has no legacy inertia rule")),
        })
    };
    match spec {
        MassSpec::Density(d) => unit(d),
        MassSpec::Mass(m) => {
            let (m1, i1) = unit(1.0)?;
            let s = if m1 > 0.0 { m / m1 } else { 0.0 };
            Ok((m, i1.map(|i| i * s)))
        }
    }
}

fn quat_to_mat(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = q;
    [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ]
}

/// Recomputes mass, centre of mass and inertia of every agent body with the
/// legacy capsule rule, then lets MuJoCo recompute its derived constants.
fn apply_legacy_inertia(
    model: &mut MjModel,
    agents: &[AgentLayout; 2],
    specs: &HashMap<String, MassSpec>,
) -> Result<(), String> {
    for &body in agents.iter().flat_map(|a| a.bodies.iter()) {
        let geoms: Vec<usize> =
            (0..model.ffi().ngeom as usize).filter(|&g| model.geom_bodyid()[g] as usize == body).collect();
        let mut parts = Vec::with_capacity(geoms.len());
        for &g in &geoms {
            let name = model.id_to_name(MjtObjBase::mjOBJ_GEOM, g).ok_or("an agent geom has no name")?;
            let spec = *specs.get(name).ok_or_else(|| format!("geom {name} not found in the XML"))?;
            let kind: MjtGeom = model.geom_type()[g].into();
            let (m, inertia) = legacy_geom_inertia(kind, model.geom_size()[g], spec)?;
            parts.push((m, inertia, model.geom_pos()[g], quat_to_mat(model.geom_quat()[g])));
        }
        let mass: f64 = parts.iter().map(|p| p.0).sum();
        if mass <= 0.0 {
            continue;
        }
        let mut com = [0.0; 3];
        for (m, _, p, _) in &parts {
            (0..3).for_each(|k| com[k] += m * p[k] / mass);
        }
        // Inertia about the body COM, in body coordinates (parallel-axis theorem).
        let mut full = [[0.0; 3]; 3];
        for (m, inertia, p, r) in &parts {
            let d = [p[0] - com[0], p[1] - com[1], p[2] - com[2]];
            let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            for i in 0..3 {
                for j in 0..3 {
                    let rot: f64 = (0..3).map(|k| r[i][k] * inertia[k] * r[j][k]).sum();
                    let shift = m * (if i == j { d2 } else { 0.0 } - d[i] * d[j]);
                    full[i][j] += rot + shift;
                }
            }
        }
        let mat: [f64; 9] = std::array::from_fn(|k| full[k / 3][k % 3]);
        let (mut eigval, mut eigvec, mut quat) = ([0.0; 3], [0.0; 9], [0.0; 4]);
        // SAFETY: all four pointers refer to arrays of the sizes mju_eig3 expects.
        unsafe { mju_eig3(&mut eigval, &mut eigvec, &mut quat, &mat) };
        model.body_mass_mut()[body] = mass;
        model.body_ipos_mut()[body] = com;
        model.body_iquat_mut()[body] = quat;
        model.body_inertia_mut()[body] = eigval;
    }
    // SAFETY: a scratch mjData is made from this very model and deleted right
    // after; mj_setConst only rewrites derived constants (subtree masses,
    // inverse weights, ...) from the new inertia.
    unsafe {
        let m = model.ffi_mut() as *mut mjModel;
        let d = mj_makeData(m);
        if d.is_null() {
            return Err("MuJoCo could not allocate data".into());
        }
        mj_setConst(m, d);
        mj_deleteData(d);
    }
    Ok(())
}

/// One running simulation of a scene: its own copy of the model (the sumo
/// games resize the arena per episode) and data.
pub struct Sim {
    pub data: MjData<Box<MjModel>>,
    pub agents: [AgentLayout; 2],
}

impl Sim {
    pub fn new(scene: &Scene) -> Sim {
        let model = Box::new(MjModel::clone(&scene.model));
        Sim { data: MjData::new(model), agents: scene.agents.clone() }
    }

    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// Sets the first size parameter (the radius) of geom `geom`.
    pub fn set_geom_radius(&mut self, geom: usize, radius: f64) {
        // SAFETY: only a geom size changes; no model dimension, index or address does.
        unsafe { self.data.model_mut() }.geom_size_mut()[geom][0] = radius;
    }

    /// gym_compete's reset: reset data, qpos = qpos0 + U(-0.1, 0.1) on every
    /// coordinate, qvel = 0.1 N(0, 1) on every dof, then a forward pass.
    pub fn reset_with_noise(&mut self, rng: &mut impl rand::Rng) {
        use rand_distr::{Distribution, StandardNormal};
        self.data.reset();
        let qpos0 = self.model().qpos0().to_vec();
        for (q, q0) in self.data.qpos_mut().iter_mut().zip(qpos0) {
            *q = q0 + rng.random_range(-0.1..0.1);
        }
        for v in self.data.qvel_mut() {
            let n: f64 = StandardNormal.sample(rng);
            *v = 0.1 * n;
        }
        self.data.forward();
    }

    /// Writes the non-zero entries of `xyz` into agent `agent`'s root
    /// position (gym_compete's `set_xyz`), then runs a forward pass.
    pub fn place_agent(&mut self, agent: usize, xyz: [f64; 3]) {
        let start = self.agents[agent].qpos.start;
        self.set_nonzero(start, &xyz);
    }

    /// Writes the non-zero entries of `values` into qpos from `start`, then forward.
    pub fn set_nonzero(&mut self, start: usize, values: &[f64]) {
        let qpos = self.data.qpos_mut();
        for (k, &v) in values.iter().enumerate() {
            if v != 0.0 {
                qpos[start + k] = v;
            }
        }
        self.data.forward();
    }

    /// One env step: the same ctrl for [`FRAME_SKIP`] substeps, then
    /// `mj_rnePostConstraint`. Errors when the state stops being finite.
    pub fn step(&mut self, actions: [&[f32]; 2]) -> Result<(), String> {
        for (a, act) in actions.iter().enumerate() {
            let range = self.agents[a].ctrl.clone();
            if act.len() != range.len() {
                return Err(format!("agent{a} sent {} actions, the game needs {}", act.len(), range.len()));
            }
            for (c, &x) in self.data.ctrl_mut()[range].iter_mut().zip(act.iter()) {
                *c = f64::from(x);
            }
        }
        for _ in 0..FRAME_SKIP {
            self.data.step();
        }
        self.data.rne_post_constraint();
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(self.data.qpos()) || !finite(self.data.qvel()) || !finite(self.data.qacc()) {
            return Err(format!("physics diverged (non-finite state) at t = {:.3} s", self.data.time()));
        }
        // MuJoCo resets the data itself when it meets a bad value, and counts a warning.
        let warnings = self.data.warning();
        for (w, what) in [
            (MjtWarning::mjWARN_BADQPOS, "position"),
            (MjtWarning::mjWARN_BADQVEL, "velocity"),
            (MjtWarning::mjWARN_BADQACC, "acceleration"),
        ] {
            if warnings[w as usize].number > 0 {
                return Err(format!("physics diverged (MuJoCo met a non-finite or huge {what} and reset the state)"));
            }
        }
        Ok(())
    }

    /// Appends the simulation's state to `out`: MuJoCo's full integration
    /// state (`mj_getState` with `mjSTATE_INTEGRATION`: time, qpos, qvel,
    /// warm start, controls, applied forces, ...), then the derived arrays
    /// the games read between steps (observations, the COM before a step).
    /// Those are the values of the last substep, which a new forward pass
    /// from the restored state would not reproduce; the next step recomputes
    /// them all from the integration state.
    pub fn save_state(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.data.state(MjtState::mjSTATE_INTEGRATION as u32));
        let d = &self.data;
        for part in [
            d.xipos().as_flattened(),
            d.xmat().as_flattened(),
            d.subtree_com().as_flattened(),
            d.cinert().as_flattened(),
            d.cvel().as_flattened(),
            d.cfrc_ext().as_flattened(),
            d.qfrc_actuator(),
        ] {
            out.extend_from_slice(part);
        }
    }

    /// Restores what [`save_state`](Self::save_state) wrote (exactly that
    /// many values, for this very scene).
    pub fn load_state(&mut self, state: &[f64]) -> Result<(), String> {
        let n = self.model().state_size(MjtState::mjSTATE_INTEGRATION as u32);
        let m = self.model().ffi();
        let (nbody, nv) = (m.nbody as usize, m.nv as usize);
        let want = n + nbody * (3 + 9 + 3 + 10 + 6 + 6) + nv;
        if state.len() != want {
            return Err(format!("the physics state has {} values, this scene needs {want}", state.len()));
        }
        let (integration, mut rest) = state.split_at(n);
        self.data.set_state(integration, MjtState::mjSTATE_INTEGRATION as u32).map_err(|e| e.to_string())?;
        let mut take = |dst: &mut [f64]| {
            let (src, tail) = rest.split_at(dst.len());
            dst.copy_from_slice(src);
            rest = tail;
        };
        take(self.data.xipos_mut().as_flattened_mut());
        take(self.data.xmat_mut().as_flattened_mut());
        take(self.data.subtree_com_mut().as_flattened_mut());
        take(self.data.cinert_mut().as_flattened_mut());
        take(self.data.cvel_mut().as_flattened_mut());
        take(self.data.cfrc_ext_mut().as_flattened_mut());
        take(self.data.qfrc_actuator_mut());
        Ok(())
    }

    pub fn qpos(&self, agent: usize) -> &[f64] {
        &self.data.qpos()[self.agents[agent].qpos.clone()]
    }

    pub fn qvel(&self, agent: usize) -> &[f64] {
        &self.data.qvel()[self.agents[agent].qvel.clone()]
    }

    /// Mass-weighted mean of the agent's body COMs (`xipos`).
    pub fn com(&self, agent: usize) -> [f64; 3] {
        let layout = &self.agents[agent];
        let (mass, xipos) = (self.model().body_mass(), self.data.xipos());
        let mut c = [0.0; 3];
        for &b in &layout.bodies {
            (0..3).for_each(|k| c[k] += mass[b] * xipos[b][k]);
        }
        c.map(|x| x / layout.mass)
    }

    /// The torso's subtree centre of mass.
    pub fn subtree_com(&self, agent: usize) -> [f64; 3] {
        self.data.subtree_com()[self.agents[agent].torso]
    }

    /// min(0.5e-6 * sum of squared unclipped cfrc_ext, 10) over the agent's bodies.
    pub fn contact_cost(&self, agent: usize) -> f64 {
        let cfrc = self.data.cfrc_ext();
        let s: f64 = self.agents[agent].bodies.iter().flat_map(|&b| cfrc[b].iter()).map(|f| f * f).sum();
        (0.5e-6 * s).min(10.0)
    }

    /// Whether any active contact (dist < 0) joins a geom of `a` and one of `b`.
    pub fn touching(&self, a: &[usize], b: &[usize]) -> bool {
        self.data.contact().iter().any(|c| {
            let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
            c.dist < 0.0 && ((a.contains(&g1) && b.contains(&g2)) || (a.contains(&g2) && b.contains(&g1)))
        })
    }

    pub fn geom_id(&self, name: &str) -> Option<usize> {
        self.model().name_to_id(MjtObjBase::mjOBJ_GEOM, name)
    }

    /// The shared part of every humanoid observation: cinert (130) | cvel (78)
    /// | qfrc_actuator (23) over the agent's bodies and dofs.
    pub fn push_inertial_state(&self, agent: usize, out: &mut ObsBuf) {
        let layout = &self.agents[agent];
        let (cinert, cvel) = (self.data.cinert(), self.data.cvel());
        layout.bodies.iter().for_each(|&b| out.extend(cinert[b]));
        layout.bodies.iter().for_each(|&b| out.extend(cvel[b]));
        out.extend(self.data.qfrc_actuator()[layout.qvel.clone()].iter().copied());
    }

    /// cfrc_ext of the agent's bodies, clipped to [-1, 1] (78).
    pub fn push_contact_forces(&self, agent: usize, out: &mut ObsBuf) {
        let cfrc = self.data.cfrc_ext();
        for &b in &self.agents[agent].bodies {
            out.extend(cfrc[b].map(|f| f.clamp(-1.0, 1.0)));
        }
    }

    /// The agent's torso orientation matrix, row-major (9).
    pub fn torso_xmat(&self, agent: usize) -> [f64; 9] {
        self.data.xmat()[self.agents[agent].torso]
    }
}

/// Writes an observation (computed in f64) into the caller's f32 buffer.
pub struct ObsBuf<'a> {
    buf: &'a mut [f32],
    len: usize,
}

impl<'a> ObsBuf<'a> {
    pub fn new(buf: &'a mut [f32]) -> Self {
        ObsBuf { buf, len: 0 }
    }

    pub fn push(&mut self, x: f64) {
        self.buf[self.len] = x as f32;
        self.len += 1;
    }

    pub fn extend(&mut self, xs: impl IntoIterator<Item = f64>) {
        xs.into_iter().for_each(|x| self.push(x));
    }

    /// Checks that exactly the whole buffer was written.
    pub fn finish(self) {
        assert_eq!(self.len, self.buf.len(), "observation layout wrote {} of {} values", self.len, self.buf.len());
    }
}
