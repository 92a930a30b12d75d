//! A camera that keeps both agents in view: it looks across the line between
//! them (fixed for the episode, from their starting places, so seat 0 is on
//! the left), at their midpoint, from far enough back that both bodies and a
//! margin fit the frame. It stands still while the agents stay well framed
//! and glides to a new framing when they leave it (a still camera keeps the
//! picture calm, and a GIF small: only the agents' pixels change).

use feint_games::sim::Sim;

/// Vertical field of view of MuJoCo's free camera (the model default).
const FOVY_DEG: f64 = 45.0;
/// How far each frame moves toward the framing the agents ask for.
const FOLLOW: f64 = 0.12;

#[derive(Debug, Clone, PartialEq)]
pub struct TwoShot {
    pub lookat: [f64; 3],
    pub distance: f64,
    /// Degrees, as MuJoCo's free camera.
    pub azimuth: f64,
    pub elevation: f64,
    /// Width / height of the frame.
    aspect: f64,
    /// Half the size of one agent (from its geoms at the start), for margins.
    agent_radius: f64,
    /// Gliding to a new framing.
    moving: bool,
}

impl TwoShot {
    /// The shot for the episode `sim` has just been reset to.
    pub fn new(sim: &Sim, aspect: f64) -> TwoShot {
        let [a, b] = torsos(sim);
        let azimuth = (b[1] - a[1]).atan2(b[0] - a[0]).to_degrees() + 90.0;
        let xpos = sim.data.geom_xpos();
        let rbound = sim.model().geom_rbound();
        let agent_radius = sim
            .agents
            .iter()
            .flat_map(|ag| ag.geoms.iter().map(move |&g| (g, ag.torso)))
            .map(|(g, torso)| {
                let t = sim.data.xpos()[torso];
                let d = (0..3).map(|k| (xpos[g][k] - t[k]).powi(2)).sum::<f64>().sqrt();
                d + rbound[g]
            })
            .fold(0.3, f64::max);
        let mut shot =
            TwoShot { lookat: [0.0; 3], distance: 0.0, azimuth, elevation: -20.0, aspect, agent_radius, moving: false };
        let (lookat, distance) = shot.target(sim);
        shot.lookat = lookat;
        shot.distance = distance;
        shot
    }

    /// Moves toward the framing of `sim`'s current state, if it is needed.
    pub fn follow(&mut self, sim: &Sim) {
        let (lookat, distance) = self.target(sim);
        let off = (0..3).map(|k| (lookat[k] - self.lookat[k]).powi(2)).sum::<f64>().sqrt() / self.distance;
        let zoom = distance / self.distance;
        if !self.moving && (off > 0.12 || !(0.8..=1.03).contains(&zoom)) {
            self.moving = true;
        } else if self.moving && off < 0.01 && (zoom - 1.0).abs() < 0.01 {
            self.moving = false;
        }
        if !self.moving {
            return;
        }
        for (now, want) in self.lookat.iter_mut().zip(lookat) {
            *now += FOLLOW * (want - *now);
        }
        self.distance += FOLLOW * (distance - self.distance);
    }

    /// Midpoint of the torsos, and the distance at which both agents fit.
    fn target(&self, sim: &Sim) -> ([f64; 3], f64) {
        let [a, b] = torsos(sim);
        let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0, ((a[2] + b[2]) / 2.0 - 0.3 * self.agent_radius).max(0.0)];
        // Separation across the view (the camera's right vector is horizontal).
        let az = self.azimuth.to_radians();
        let right = [az.sin(), -az.cos()];
        let across = ((b[0] - a[0]) * right[0] + (b[1] - a[1]) * right[1]).abs();
        let depth = ((b[0] - a[0]) * az.cos() + (b[1] - a[1]) * az.sin()).abs();
        let tan_v = (FOVY_DEG.to_radians() / 2.0).tan();
        let tan_h = tan_v * self.aspect;
        let margin = 1.6 * self.agent_radius;
        let fit_h = (across / 2.0 + margin) / tan_h + depth / 2.0;
        let fit_v = (self.agent_radius * 1.3) / tan_v;
        (mid, fit_h.max(fit_v))
    }
}

fn torsos(sim: &Sim) -> [[f64; 3]; 2] {
    [0, 1].map(|a| sim.data.xpos()[sim.agents[a].torso])
}
