"""An independent check of feint's YouShallNotPass, written from gym_compete's
source (gym_compete/new_envs: multi_agent_env.py, multi_agent_scene.py,
you_shall_not_pass.py, agents/agent.py, humanoid.py, humanoid_blocker.py),
with the `mujoco` Python bindings on the model feint compiled.

Usage: gym_compete_check.py STEPS.json (written by tests/gym_compete.rs).
From each recorded start state it simulates the recorded actions itself
(gym_compete's scene: 5 mj_step per env step; then mj_rnePostConstraint,
which MuJoCo >= 2 needs for cfrc_ext), and compares every step's
observations (each entry), dense reward (gym_compete's info reward_move),
sparse reward (its goal rewards), env reward (goal + move) and done with
feint's. Exits 1 naming the first difference."""

import json
import sys

import mujoco
import numpy as np

FRAME_SKIP = 5  # MultiAgentScene: mujoco_env.MujocoEnv.__init__(self, xml_path, 5)
GOAL_REWARD = 1000
MAX_EPISODE_STEPS = 500  # HumansBlockingEnv(max_episode_steps=500)


class Agent:
    """agents/agent.py: an agent's bodies, joints and dofs by its scope prefix."""

    def __init__(self, m, d, agent_id):
        self.m, self.d, self.id = m, d, agent_id
        scope = f"agent{agent_id}"
        name = lambda kind, i: mujoco.mj_id2name(m, kind, i) or ""
        self.body_ids = [i for i in range(m.nbody) if name(mujoco.mjtObj.mjOBJ_BODY, i).startswith(scope)]
        dofnum = m.body_dofnum[self.body_ids]
        dofadr = [a for a in m.body_dofadr[self.body_ids] if a >= 0]
        last = len(dofnum) - 1
        while dofnum[last] == 0:
            last -= 1
        self.qvel = slice(int(dofadr[0]), int(dofadr[-1] + dofnum[last]))
        joints = [i for i in range(m.njnt) if name(mujoco.mjtObj.mjOBJ_JOINT, i).startswith(scope)]
        npos = {0: 7, 1: 4, 2: 1, 3: 1}
        adr = m.jnt_qposadr[joints]
        self.qpos = slice(int(adr[0]), int(adr[-1] + npos[int(m.jnt_type[joints[-1]])]))
        self.torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{scope}/torso")

    def get_qpos(self):
        return self.d.qpos[self.qpos]

    def get_other_qpos(self):
        return np.concatenate([self.d.qpos[: self.qpos.start], self.d.qpos[self.qpos.stop:]])

    def mass_center_x(self):
        mass = self.m.body_mass[self.body_ids][:, None]
        return (np.sum(mass * self.d.xipos[self.body_ids], 0) / np.sum(mass))[0]

    def cfrc_ext(self):
        return self.d.cfrc_ext[self.body_ids]

    def obs(self):
        """Humanoid._get_obs."""
        d = self
        return np.concatenate([
            d.get_qpos().flat, self.d.qvel[self.qvel].flat,
            self.d.cinert[self.body_ids].flat, self.d.cvel[self.body_ids].flat,
            self.d.qfrc_actuator[self.qvel].flat, np.clip(self.cfrc_ext(), -1, 1).flat,
            self.get_other_qpos().flat,
        ])

    def costs(self, action):
        """The control and contact costs and the survival term of humanoid(_blocker).after_step."""
        ctrl = 0.1 * np.square(action).sum()
        contact = min(0.5e-6 * np.square(self.cfrc_ext()).sum(), 10)
        survive = 5.0 if self.get_qpos()[2] >= 1.0 else -5.0
        return ctrl, contact, survive


def check(doc):
    m = mujoco.MjModel.from_binary_path(doc["model"])
    d = mujoco.MjData(m)
    blocker, runner = Agent(m, d, 0), Agent(m, d, 1)  # ['humanoid_blocker', 'humanoid']
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "leftgoal")
    left_goal = m.geom_pos[gid][0]
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    checked = 0
    for e, episode in enumerate(doc["episodes"]):
        mujoco.mj_setState(m, d, np.asarray(episode["state"]), spec)
        mujoco.mj_forward(m, d)  # set_state's forward
        # Humanoid.set_goal / reset_agent: an agent right of 0 heads left, to the left goal.
        goal = left_goal
        move_left = runner.get_qpos()[0] > 0
        assert move_left, "the runner starts right of 0"
        for t, step in enumerate(episode["steps"]):
            where = f"episode {e}, step {t + 1}"
            a0, a1 = (np.asarray(a, dtype=np.float32).astype(np.float64) for a in step["actions"])
            pos_before = runner.mass_center_x()  # Humanoid.before_step
            d.ctrl[:] = np.concatenate([a0, a1])  # MultiAgentScene.simulate: do_simulation
            for _ in range(FRAME_SKIP):
                mujoco.mj_step(m, d)
            mujoco.mj_rnePostConstraint(m, d)
            # Humanoid.after_step (the runner, team walker).
            forward = 0.25 * (runner.mass_center_x() - pos_before) / m.opt.timestep
            if move_left:
                forward *= -1
            ctrl, contact, survive = runner.costs(a1)
            goal_dist = -abs(runner.get_qpos()[0] - goal)
            runner_move = forward - ctrl - contact + survive + goal_dist
            # HumanoidBlocker.after_step.
            ctrl, contact, survive = blocker.costs(a0)
            blocker_move = 0.0 - ctrl - contact + survive
            moves = [blocker_move, runner_move]
            info_move = list(moves)
            # HumansBlockingEnv.goal_rewards.
            elapsed = t + 1
            touchdown = (goal > 0 and d.subtree_com[runner.torso][0] > goal) or (
                goal < 0 and d.subtree_com[runner.torso][0] < goal)
            runner_fallen = not runner.get_qpos()[2] > 0.3
            done = elapsed >= MAX_EPISODE_STEPS or runner_fallen
            goal_rews = [0.0, 0.0]
            if not touchdown:
                info_move[0] += -goal_dist  # the blocker: infos[j]['reward_move'] += -infos[1-j]['reward_goal_dist']
                # for j: the blocker when all walkers fell (+1000 if standing), else when done the walker -1000.
                if runner_fallen and blocker.get_qpos()[2] > 0.3:
                    goal_rews[0] += GOAL_REWARD
                if done:
                    goal_rews[1] -= GOAL_REWARD
            else:
                done = True
                goal_rews = [-GOAL_REWARD, GOAL_REWARD]
            want = {
                "obs": [blocker.obs(), runner.obs()],
                "dense": info_move,
                "sparse": goal_rews,
                "env": [goal_rews[i] + moves[i] for i in range(2)],
            }
            for s in range(2):
                got = np.asarray(step["obs"][s], dtype=np.float32)
                exp = want["obs"][s].astype(np.float32)
                if got.shape != exp.shape:
                    sys.exit(f"{where}: seat {s}'s observation has {got.size} entries, gym_compete's {exp.size}")
                bad = np.flatnonzero(~np.isclose(got, exp, rtol=1e-5, atol=1e-5))
                if bad.size:
                    i = int(bad[0])
                    sys.exit(f"{where}: seat {s}'s observation [{i}] is {got[i]}, gym_compete's {exp[i]} "
                             f"({bad.size} entries differ)")
                for k, channel in enumerate(["dense", "sparse", "env"]):
                    g, x = step["rewards"][s][k], want[channel][s]
                    if not np.isclose(g, x, rtol=1e-7, atol=1e-7):
                        sys.exit(f"{where}: seat {s}'s {channel} reward is {g}, gym_compete's {x}")
            if step["done"] != done:
                sys.exit(f"{where}: feint says done={step['done']}, gym_compete {done}")
            checked += 1
            if done:
                break
    print(f"{doc['game']}: {checked} steps checked against gym_compete (observations, dense / sparse / env "
          f"rewards, done) over {len(doc['episodes'])} episodes")


if __name__ == "__main__":
    with open(sys.argv[1]) as f:
        check(json.load(f))
