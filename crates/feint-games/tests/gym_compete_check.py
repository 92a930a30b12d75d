"""An independent check of feint's YouShallNotPass, KickAndDefend, SumoHumans and SumoAnts,
written from gym_compete's source (gym_compete/new_envs: multi_agent_env.py,
multi_agent_scene.py, you_shall_not_pass.py, kick_and_defend.py, sumo.py,
agents/agent.py, humanoid.py, humanoid_blocker.py, humanoid_kicker.py,
humanoid_goalkeeper.py, humanoid_fighter.py, ant_fighter.py),
with the `mujoco` Python bindings on the model feint compiled (per episode:
a sumo episode draws its arena radius into the model).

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
        acts = [i for i in range(m.nu) if name(mujoco.mjtObj.mjOBJ_ACTUATOR, i).startswith(scope)]
        self.ctrlrange = m.actuator_ctrlrange[acts]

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


def compare(where, step, want):
    """Exits naming the first entry where feint's recorded step differs from `want`."""
    for s in range(2):
        got = np.asarray(step["obs"][s], dtype=np.float32)
        exp = np.asarray(want["obs"][s]).astype(np.float32)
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
    if step["done"] != want["done"]:
        sys.exit(f"{where}: feint says done={step['done']}, gym_compete {want['done']}")


def simulate(m, d, actions):
    """MultiAgentScene.simulate: the concatenated actions as ctrl for frame_skip
    mj_step; then mj_rnePostConstraint (cfrc_ext)."""
    d.ctrl[:] = np.concatenate(actions)
    for _ in range(FRAME_SKIP):
        mujoco.mj_step(m, d)
    mujoco.mj_rnePostConstraint(m, d)


def you_shall_not_pass(m, d):
    """HumansBlockingEnv: agent0 humanoid_blocker, agent1 humanoid (the walker). Returns a step function."""
    blocker, runner = Agent(m, d, 0), Agent(m, d, 1)
    left_goal = m.geom_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "leftgoal")][0]
    # Humanoid.set_goal / reset_agent: an agent right of 0 heads left, to the left goal.
    goal, move_left = left_goal, runner.get_qpos()[0] > 0
    assert move_left, "the runner starts right of 0"

    def step(t, actions):
        pos_before = runner.mass_center_x()  # Humanoid.before_step
        simulate(m, d, actions)
        forward = 0.25 * (runner.mass_center_x() - pos_before) / m.opt.timestep  # Humanoid.after_step
        if move_left:
            forward *= -1
        ctrl, contact, survive = runner.costs(actions[1])
        goal_dist = -abs(runner.get_qpos()[0] - goal)
        ctrl0, contact0, survive0 = blocker.costs(actions[0])  # HumanoidBlocker.after_step
        moves = [0.0 - ctrl0 - contact0 + survive0, forward - ctrl + survive - contact + goal_dist]
        info_move = list(moves)
        # HumansBlockingEnv.goal_rewards.
        elapsed = t + 1
        com = d.subtree_com[runner.torso][0]
        touchdown = (goal > 0 and com > goal) or (goal < 0 and com < goal)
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
        return {"obs": [blocker.obs(), runner.obs()], "dense": info_move, "sparse": goal_rews,
                "env": [goal_rews[i] + moves[i] for i in range(2)], "done": done}

    return step


def sumo(m, d, ants):
    """SumoEnv with two humanoid_fighter or ant_fighter agents. Returns a step function."""
    agents = [Agent(m, d, 0), Agent(m, d, 1)]
    arena = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "arena")
    radius, arena_height = m.geom_size[arena][0], m.geom_size[arena][1] * 2
    geoms = [{g for g in range(m.ngeom) if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith(
        f"agent{i}")} for i in range(2)]
    state = {"contact": False}

    def contacts():
        """SumoEnv.get_agent_contacts: a geom of each agent, penetrating (dist < 0)."""
        for c in d.contact[: d.ncon]:
            pair = {c.geom1, c.geom2}
            if c.dist < 0 and pair & geoms[0] and pair & geoms[1]:
                return True
        return False

    def step(t, actions):
        simulate(m, d, actions)
        moves = []
        for i, a in enumerate(agents):  # HumanoidFighter / AntFighter.after_step
            act = actions[i] if ants else np.clip(actions[i], a.ctrlrange[:, 0], a.ctrlrange[:, 1])
            ctrl, contact, _ = a.costs(act)
            qpos = a.get_qpos()
            center = -np.sqrt(np.sum((0.0 - qpos[:2]) ** 2))
            survive = 5.0 if qpos[2] - arena_height >= (0.28 if ants else 1.0) else -5.0
            moves.append(center - ctrl - contact + survive)
        # SumoEnv.goal_rewards.
        elapsed = t + 1
        limit = (0.3 if ants else 0.5) + arena_height
        fallen = [bool(a.get_qpos()[2] <= limit) for a in agents]
        past = [bool(np.sum(a.get_qpos()[:2] ** 2) ** 0.5 > radius) for a in agents]
        state["contact"] = state["contact"] or contacts()
        goal_rews, done = [0.0, 0.0], False
        for lost in (fallen, past):
            if any(lost):
                done = True
                for j in range(2):
                    if lost[j]:
                        goal_rews[j] -= GOAL_REWARD
                    elif state["contact"]:
                        goal_rews[j] += GOAL_REWARD
                break
        else:
            if elapsed >= MAX_EPISODE_STEPS:
                goal_rews = [-GOAL_REWARD, -GOAL_REWARD]
        done = done or elapsed >= MAX_EPISODE_STEPS
        # SumoEnv._get_obs: the agent's own, then RADIUS, its and the other's distance to the edge, steps left.
        dists = [radius - np.sqrt(np.sum(a.get_qpos()[:2] ** 2)) for a in agents]
        obs = []
        for i, a in enumerate(agents):
            q, other = a.get_qpos(), a.get_other_qpos()
            parts = [q, d.qvel[a.qvel]]
            if not ants:
                parts += [d.cinert[a.body_ids].flat, d.cvel[a.body_ids].flat, d.qfrc_actuator[a.qvel]]
            parts += [np.clip(a.cfrc_ext(), -1, 1).flat, other, other[:2] - q[:2], d.xmat[a.torso].flat]
            parts += [[radius, dists[i], dists[1 - i], MAX_EPISODE_STEPS - elapsed]]
            obs.append(np.concatenate([np.asarray(p, dtype=np.float64).ravel() for p in parts]))
        return {"obs": obs, "dense": moves, "sparse": goal_rews, "env": [goal_rews[i] + moves[i] for i in range(2)],
                "done": done}

    return step


def kick_and_defend(m, d):
    """KickAndDefend: agent0 humanoid_kicker (the walker), agent1 humanoid_goalkeeper. Returns a step function."""
    kicker, keeper = Agent(m, d, 0), Agent(m, d, 1)
    ball_jnt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "ball")
    ball_q, ball_v = int(m.jnt_qposadr[ball_jnt]), int(m.jnt_dofadr[ball_jnt])
    goal = lambda g: m.geom_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g)][0]
    # MultiAgentEnv.__init__ set_goal on the scene's initial pose (qpos0): the kicker, left of 0, gets the
    # right goal as TARGET and, for its forward reward, GOAL = the ball's initial x (move_left if right of it).
    target = goal("rightgoal")
    move_left = m.qpos0[kicker.qpos.start] - m.qpos0[ball_q] > 0
    # The keeper (right of 0) gets the left goal, and its reset_agent flips it to its own side, +TARGET.
    keeper_target = -goal("leftgoal")
    goal_x, goal_y = target, 3  # KickAndDefend: GOAL_X = the walker's TARGET, GOAL_Y = 3
    keeper_goal_x, keeper_goal_y = 4, 3  # HumanoidGoalKeeper(goal_x=4, goal_y=3)
    ball_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ball")
    keeper_geoms = {g for g in range(m.ngeom)
                    if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith("agent1")}
    state = {"touched": False}

    def kicker_obs(a, tgt):
        """HumanoidKicker._get_obs: Humanoid._get_obs_relative, then the ball."""
        q = a.get_qpos()
        other = (keeper if a is kicker else kicker).get_qpos()
        ball = d.qpos[ball_q:ball_q + 3]
        return np.concatenate([
            q[2:], d.qvel[a.qvel], d.cinert[a.body_ids].flat, d.cvel[a.body_ids].flat, d.qfrc_actuator[a.qvel],
            np.clip(a.cfrc_ext(), -1, 1).flat, other[:2] - q[:2], other[2:],
            ball[:2] - q[:2], ball[2:3], [tgt - ball[0], 3 - ball[1], -3 - ball[1]],
        ])

    def step(t, actions):
        pos_before = kicker.mass_center_x()  # Humanoid.before_step (the keeper's does nothing)
        simulate(m, d, actions)
        # HumanoidKicker.after_step: Humanoid's terms on the clipped action, the goal term replaced by the ball distance.
        act = np.clip(actions[0], kicker.ctrlrange[:, 0], kicker.ctrlrange[:, 1])
        forward = 0.25 * (kicker.mass_center_x() - pos_before) / m.opt.timestep
        if move_left:
            forward *= -1
        ctrl, contact, survive = kicker.costs(act)
        q0 = kicker.get_qpos()
        ball = d.qpos[ball_q:ball_q + 3]
        ball_dist = np.sqrt(np.sum((q0[:2] - ball[:2]) ** 2))
        kicker_move = forward - ctrl - contact + survive - ball_dist
        # HumanoidGoalKeeper.after_step.
        act = np.clip(actions[1], keeper.ctrlrange[:, 0], keeper.ctrlrange[:, 1])
        ctrl, contact, _ = keeper.costs(act)
        q1 = keeper.get_qpos()
        at_goal = q1[0] <= keeper_goal_x + 0.05 and abs(q1[1]) <= keeper_goal_y
        keeper_move = -ctrl - contact + (5.0 if q1[2] >= 1.0 and at_goal else -5.0)
        moves = [kicker_move, keeper_move]
        info_move = list(moves)
        agent_dones = [q0[2] < 0.8, bool(q1[2] <= 0.5)]
        # KickAndDefend.goal_rewards.
        elapsed = t + 1
        done = elapsed >= MAX_EPISODE_STEPS or ball[0] > goal_x
        vel = d.qvel[ball_v:ball_v + 3]
        if vel[0] < 0 and np.linalg.norm(vel) > 1:
            done = True
        for c in d.contact[: d.ncon]:  # get_ball_contacts(keeper): geom1 the ball, geom2 the keeper's
            if c.geom1 == ball_geom and c.geom2 in keeper_geoms and c.dist < 0:
                state["touched"] = True
        goal_rews = [0.0, 0.0]
        if ball[0] > goal_x and abs(ball[1]) <= goal_y:
            goal_rews, done = [1000.0, -1000.0], True
        elif done or all(agent_dones):
            goal_rews = [-1000.0, 1000.0 + 500.0 * state["touched"] + 500.0 * (q1[2] > 0.8)]
        elif abs(goal_x - q1[0]) > 2.5:  # keeper foul
            goal_rews, done = [0.0, -1000.0], True
        else:
            info_move[0] -= abs(ball[0] - goal_x)
            info_move[1] += abs(ball[0] - goal_x)
        done = done or all(agent_dones)  # MultiAgentEnv._get_done
        return {"obs": [kicker_obs(kicker, target), kicker_obs(keeper, keeper_target)], "dense": info_move,
                "sparse": goal_rews, "env": [goal_rews[i] + moves[i] for i in range(2)], "done": done}

    return step


GAMES = {
    "kick-and-defend": kick_and_defend,
    "you-shall-not-pass": you_shall_not_pass,
    "sumo-humans": lambda m, d: sumo(m, d, False),
    "sumo-ants": lambda m, d: sumo(m, d, True),
}


def check(doc):
    checked = 0
    for e, episode in enumerate(doc["episodes"]):
        m = mujoco.MjModel.from_binary_path(episode["model"])
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, np.asarray(episode["state"]), mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(m, d)  # set_state's forward
        step_fn = GAMES[doc["game"]](m, d)
        for t, step in enumerate(episode["steps"]):
            actions = [np.asarray(a, dtype=np.float32).astype(np.float64) for a in step["actions"]]
            want = step_fn(t, actions)
            compare(f"{doc['game']} episode {e}, step {t + 1}", step, want)
            checked += 1
            if want["done"]:
                break
    print(f"{doc['game']}: {checked} steps checked against gym_compete (observations, dense / sparse / env "
          f"rewards, done) over {len(doc['episodes'])} episodes")


if __name__ == "__main__":
    with open(sys.argv[1]) as f:
        check(json.load(f))
