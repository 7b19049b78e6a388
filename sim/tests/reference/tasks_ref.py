# The reference env of sim/tests/tasks.rs: mj_envs' door-v0, hammer-v0, pen-v0 and relocate-v0,
# reimplemented line by line from mj_envs' hand_manipulation_suite/{door,hammer,pen,relocate}_v0.py
# (with mjrl's MujocoEnv: reset = sim.reset + forward + reset_model; set_state = qpos, qvel,
# forward; do_simulation = ctrl then frame_skip mj_step) and mj_envs/utils/quatmath.py, on
# MuJoCo's own Python binding (mujoco==3.17.0, pinned in scripts/pyenv.sh).
#
# Reads one JSON request on stdin:
#   {"model_dir": ".deps/adroit", "task": "door", "seed": 0, "episodes": [
#      {"init": {get_env_state keys}, "actions": [[...], ...]}                      # open loop
#    | {"init": {...}, "expert": "sim/policies/dapg-door-v0-policy.json", "steps": 200}  # mean action
#    | {"init": {...}, "actions": [...], "restore": {"state": {get_env_state keys}, "after": k}}
#   ]}
# An episode is env.reset() then env.set_env_state(init) (mj_envs' way to start from a state),
# then steps; an expert episode stops after a step with done (mjrl's do_rollout). With
# "restore", after k steps the env's set_env_state(state) is called and the steps go on.
# Answers {"episodes": [{"obs0": [...], "steps": [{"obs", "reward", "goal", "done",
# "action"}], "final_state": {get_env_state}}]} on stdout.
import json
import sys

import mujoco
import numpy as np

ADD_BONUS_REWARDS = True
_FLOAT_EPS = np.finfo(np.float64).eps
_EPS4 = _FLOAT_EPS * 4.0


# --- mj_envs/utils/quatmath.py ------------------------------------------------------------------
def euler2quat(euler):
    euler = np.asarray(euler, dtype=np.float64)
    ai, aj, ak = euler[..., 2] / 2, -euler[..., 1] / 2, euler[..., 0] / 2
    si, sj, sk = np.sin(ai), np.sin(aj), np.sin(ak)
    ci, cj, ck = np.cos(ai), np.cos(aj), np.cos(ak)
    cc, cs = ci * ck, ci * sk
    sc, ss = si * ck, si * sk
    quat = np.empty(euler.shape[:-1] + (4,), dtype=np.float64)
    quat[..., 0] = cj * cc + sj * ss
    quat[..., 3] = cj * sc - sj * cs
    quat[..., 2] = -(cj * ss + sj * cc)
    quat[..., 1] = cj * cs - sj * sc
    return quat


def mat2euler(mat):
    mat = np.asarray(mat, dtype=np.float64)
    cy = np.sqrt(mat[..., 2, 2] * mat[..., 2, 2] + mat[..., 1, 2] * mat[..., 1, 2])
    condition = cy > _EPS4
    euler = np.empty(mat.shape[:-1], dtype=np.float64)
    euler[..., 2] = np.where(condition, -np.arctan2(mat[..., 0, 1], mat[..., 0, 0]), -np.arctan2(-mat[..., 1, 0], mat[..., 1, 1]))
    euler[..., 1] = np.where(condition, -np.arctan2(-mat[..., 0, 2], cy), -np.arctan2(-mat[..., 0, 2], cy))
    euler[..., 0] = np.where(condition, -np.arctan2(mat[..., 1, 2], mat[..., 2, 2]), 0.0)
    return euler


def quat2mat(quat):
    quat = np.asarray(quat, dtype=np.float64)
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    Nq = np.sum(quat * quat, axis=-1)
    s = 2.0 / Nq
    X, Y, Z = x * s, y * s, z * s
    wX, wY, wZ = w * X, w * Y, w * Z
    xX, xY, xZ = x * X, x * Y, x * Z
    yY, yZ, zZ = y * Y, y * Z, z * Z
    mat = np.empty(quat.shape[:-1] + (3, 3), dtype=np.float64)
    mat[..., 0, 0] = 1.0 - (yY + zZ)
    mat[..., 0, 1] = xY - wZ
    mat[..., 0, 2] = xZ + wY
    mat[..., 1, 0] = xY + wZ
    mat[..., 1, 1] = 1.0 - (xX + zZ)
    mat[..., 1, 2] = yZ - wX
    mat[..., 2, 0] = xZ - wY
    mat[..., 2, 1] = yZ + wX
    mat[..., 2, 2] = 1.0 - (xX + yY)
    return np.where((Nq > _FLOAT_EPS)[..., np.newaxis, np.newaxis], mat, np.eye(3))


def quat2euler(quat):
    return mat2euler(quat2mat(quat))


# --- mjrl's MujocoEnv on the mujoco binding -----------------------------------------------------
class MujocoEnv:
    def __init__(self, model_path, frame_skip, seed):
        self.model = mujoco.MjModel.from_xml_path(model_path)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)  # mujoco_py's MjSim computes positions at load
        self.frame_skip = frame_skip
        self.init_qpos = self.data.qpos.ravel().copy()
        self.init_qvel = self.data.qvel.ravel().copy()
        observation, _reward, done, _info = self.step(np.zeros(self.model.nu))
        assert not done
        self.np_random = np.random.RandomState(seed)

    def name2id(self, kind, name):
        return mujoco.mj_name2id(self.model, kind, name)

    def reset(self):
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        return self.reset_model()

    def set_state(self, qpos, qvel):
        assert qpos.shape == (self.model.nq,) and qvel.shape == (self.model.nv,)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    def do_simulation(self, ctrl, n_frames):
        for i in range(self.model.nu):
            self.data.ctrl[i] = ctrl[i]
        for _ in range(n_frames):
            mujoco.mj_step(self.model, self.data)

    def set_v0_gains(self):
        a = lambda n: self.name2id(mujoco.mjtObj.mjOBJ_ACTUATOR, n)
        m = self.model
        m.actuator_gainprm[a('A_WRJ1'):a('A_WRJ0') + 1, :3] = np.array([10, 0, 0])
        m.actuator_gainprm[a('A_FFJ3'):a('A_THJ0') + 1, :3] = np.array([1, 0, 0])
        m.actuator_biasprm[a('A_WRJ1'):a('A_WRJ0') + 1, :3] = np.array([0, -10, 0])
        m.actuator_biasprm[a('A_FFJ3'):a('A_THJ0') + 1, :3] = np.array([0, -1, 0])

    def scale(self, a):
        a = np.clip(a, -1.0, 1.0)
        try:
            return self.act_mid + a * self.act_rng
        except AttributeError:
            return a  # only for the initialization phase

    def set_act_range(self):
        self.act_mid = np.mean(self.model.actuator_ctrlrange, axis=1)
        self.act_rng = 0.5 * (self.model.actuator_ctrlrange[:, 1] - self.model.actuator_ctrlrange[:, 0])


BODY, SITE, JOINT, SENSOR = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_SENSOR


# --- door_v0.py ---------------------------------------------------------------------------------
class DoorEnvV0(MujocoEnv):
    def __init__(self, model_dir, seed):
        self.door_hinge_did = 0
        self.door_bid = 0
        self.grasp_sid = 0
        self.handle_sid = 0
        MujocoEnv.__init__(self, model_dir + '/adroit_door.xml', 5, seed)
        self.set_v0_gains()
        ob = self.reset_model()
        self.set_act_range()
        self.door_hinge_did = self.model.jnt_dofadr[self.name2id(JOINT, 'door_hinge')]
        self.grasp_sid = self.name2id(SITE, 'S_grasp')
        self.handle_sid = self.name2id(SITE, 'S_handle')
        self.door_bid = self.name2id(BODY, 'frame')

    def step(self, a):
        a = self.scale(a)
        self.do_simulation(a, self.frame_skip)
        ob = self.get_obs()
        handle_pos = self.data.site_xpos[self.handle_sid].ravel()
        palm_pos = self.data.site_xpos[self.grasp_sid].ravel()
        door_pos = self.data.qpos[self.door_hinge_did]
        reward = -0.1 * np.linalg.norm(palm_pos - handle_pos)
        reward += -0.1 * (door_pos - 1.57) * (door_pos - 1.57)
        reward += -1e-5 * np.sum(self.data.qvel ** 2)
        if ADD_BONUS_REWARDS:
            if door_pos > 0.2:
                reward += 2
            if door_pos > 1.0:
                reward += 8
            if door_pos > 1.35:
                reward += 10
        goal_achieved = True if door_pos >= 1.35 else False
        return ob, reward, False, dict(goal_achieved=goal_achieved)

    def get_obs(self):
        qp = self.data.qpos.ravel()
        handle_pos = self.data.site_xpos[self.handle_sid].ravel()
        palm_pos = self.data.site_xpos[self.grasp_sid].ravel()
        door_pos = np.array([self.data.qpos[self.door_hinge_did]])
        if door_pos > 1.0:
            door_open = 1.0
        else:
            door_open = -1.0
        latch_pos = qp[-1]
        return np.concatenate([qp[1:-2], [latch_pos], door_pos, palm_pos, handle_pos, palm_pos - handle_pos, [door_open]])

    def reset_model(self):
        qp = self.init_qpos.copy()
        qv = self.init_qvel.copy()
        self.set_state(qp, qv)
        self.model.body_pos[self.door_bid, 0] = self.np_random.uniform(low=-0.3, high=-0.2)
        self.model.body_pos[self.door_bid, 1] = self.np_random.uniform(low=0.25, high=0.35)
        self.model.body_pos[self.door_bid, 2] = self.np_random.uniform(low=0.252, high=0.35)
        mujoco.mj_forward(self.model, self.data)
        return self.get_obs()

    def get_env_state(self):
        qp = self.data.qpos.ravel().copy()
        qv = self.data.qvel.ravel().copy()
        door_body_pos = self.model.body_pos[self.door_bid].ravel().copy()
        return dict(qpos=qp, qvel=qv, door_body_pos=door_body_pos)

    def set_env_state(self, state_dict):
        qp = state_dict['qpos']
        qv = state_dict['qvel']
        self.set_state(qp, qv)
        self.model.body_pos[self.door_bid] = state_dict['door_body_pos']
        mujoco.mj_forward(self.model, self.data)


# --- hammer_v0.py -------------------------------------------------------------------------------
class HammerEnvV0(MujocoEnv):
    def __init__(self, model_dir, seed):
        self.target_obj_sid = -1
        self.S_grasp_sid = -1
        self.obj_bid = -1
        self.tool_sid = -1
        self.goal_sid = -1
        MujocoEnv.__init__(self, model_dir + '/adroit_hammer.xml', 5, seed)
        self.set_v0_gains()
        self.target_obj_sid = self.name2id(SITE, 'S_target')
        self.S_grasp_sid = self.name2id(SITE, 'S_grasp')
        self.obj_bid = self.name2id(BODY, 'Object')
        self.tool_sid = self.name2id(SITE, 'tool')
        self.goal_sid = self.name2id(SITE, 'nail_goal')
        self.set_act_range()

    def step(self, a):
        a = self.scale(a)
        self.do_simulation(a, self.frame_skip)
        ob = self.get_obs()
        obj_pos = self.data.xpos[self.obj_bid].ravel()
        palm_pos = self.data.site_xpos[self.S_grasp_sid].ravel()
        tool_pos = self.data.site_xpos[self.tool_sid].ravel()
        target_pos = self.data.site_xpos[self.target_obj_sid].ravel()
        goal_pos = self.data.site_xpos[self.goal_sid].ravel()
        reward = -0.1 * np.linalg.norm(palm_pos - obj_pos)
        reward -= np.linalg.norm((tool_pos - target_pos))
        reward -= 10 * np.linalg.norm(target_pos - goal_pos)
        reward -= 1e-2 * np.linalg.norm(self.data.qvel.ravel())
        if ADD_BONUS_REWARDS:
            if obj_pos[2] > 0.04 and tool_pos[2] > 0.04:
                reward += 2
            if (np.linalg.norm(target_pos - goal_pos) < 0.020):
                reward += 25
            if (np.linalg.norm(target_pos - goal_pos) < 0.010):
                reward += 75
        goal_achieved = True if np.linalg.norm(target_pos - goal_pos) < 0.010 else False
        return ob, reward, False, dict(goal_achieved=goal_achieved)

    def get_obs(self):
        qp = self.data.qpos.ravel()
        qv = np.clip(self.data.qvel.ravel(), -1.0, 1.0)
        obj_pos = self.data.xpos[self.obj_bid].ravel()
        obj_rot = quat2euler(self.data.xquat[self.obj_bid].ravel()).ravel()
        palm_pos = self.data.site_xpos[self.S_grasp_sid].ravel()
        target_pos = self.data.site_xpos[self.target_obj_sid].ravel()
        nail_impact = np.clip(self.data.sensordata[self.name2id(SENSOR, 'S_nail')], -1.0, 1.0)
        return np.concatenate([qp[:-6], qv[-6:], palm_pos, obj_pos, obj_rot, target_pos, np.array([nail_impact])])

    def reset_model(self):
        mujoco.mj_resetData(self.model, self.data)
        target_bid = self.name2id(BODY, 'nail_board')
        self.model.body_pos[target_bid, 2] = self.np_random.uniform(low=0.1, high=0.25)
        mujoco.mj_forward(self.model, self.data)
        return self.get_obs()

    def get_env_state(self):
        qpos = self.data.qpos.ravel().copy()
        qvel = self.data.qvel.ravel().copy()
        board_pos = self.model.body_pos[self.name2id(BODY, 'nail_board')].copy()
        target_pos = self.data.site_xpos[self.target_obj_sid].ravel().copy()
        return dict(qpos=qpos, qvel=qvel, board_pos=board_pos, target_pos=target_pos)

    def set_env_state(self, state_dict):
        qp = state_dict['qpos']
        qv = state_dict['qvel']
        board_pos = state_dict['board_pos']
        self.set_state(qp, qv)
        self.model.body_pos[self.name2id(BODY, 'nail_board')] = board_pos
        mujoco.mj_forward(self.model, self.data)


# --- pen_v0.py ----------------------------------------------------------------------------------
class PenEnvV0(MujocoEnv):
    def __init__(self, model_dir, seed):
        self.target_obj_bid = 0
        self.S_grasp_sid = 0
        self.eps_ball_sid = 0
        self.obj_bid = 0
        self.obj_t_sid = 0
        self.obj_b_sid = 0
        self.tar_t_sid = 0
        self.tar_b_sid = 0
        self.pen_length = 1.0
        self.tar_length = 1.0
        MujocoEnv.__init__(self, model_dir + '/adroit_pen.xml', 5, seed)
        self.set_v0_gains()
        self.target_obj_bid = self.name2id(BODY, 'target')
        self.S_grasp_sid = self.name2id(SITE, 'S_grasp')
        self.obj_bid = self.name2id(BODY, 'Object')
        self.eps_ball_sid = self.name2id(SITE, 'eps_ball')
        self.obj_t_sid = self.name2id(SITE, 'object_top')
        self.obj_b_sid = self.name2id(SITE, 'object_bottom')
        self.tar_t_sid = self.name2id(SITE, 'target_top')
        self.tar_b_sid = self.name2id(SITE, 'target_bottom')
        self.pen_length = np.linalg.norm(self.data.site_xpos[self.obj_t_sid] - self.data.site_xpos[self.obj_b_sid])
        self.tar_length = np.linalg.norm(self.data.site_xpos[self.tar_t_sid] - self.data.site_xpos[self.tar_b_sid])
        self.set_act_range()

    def step(self, a):
        a = np.clip(a, -1.0, 1.0)
        try:
            starting_up = False
            a = self.act_mid + a * self.act_rng
        except AttributeError:
            starting_up = True
            a = a
        self.do_simulation(a, self.frame_skip)
        obj_pos = self.data.xpos[self.obj_bid].ravel()
        desired_loc = self.data.site_xpos[self.eps_ball_sid].ravel()
        obj_orien = (self.data.site_xpos[self.obj_t_sid] - self.data.site_xpos[self.obj_b_sid]) / self.pen_length
        desired_orien = (self.data.site_xpos[self.tar_t_sid] - self.data.site_xpos[self.tar_b_sid]) / self.tar_length
        dist = np.linalg.norm(obj_pos - desired_loc)
        reward = -dist
        orien_similarity = np.dot(obj_orien, desired_orien)
        reward += orien_similarity
        if ADD_BONUS_REWARDS:
            if dist < 0.075 and orien_similarity > 0.9:
                reward += 10
            if dist < 0.075 and orien_similarity > 0.95:
                reward += 50
        done = False
        if obj_pos[2] < 0.075:
            reward -= 5
            done = True if not starting_up else False
        goal_achieved = True if (dist < 0.075 and orien_similarity > 0.95) else False
        return self.get_obs(), reward, done, dict(goal_achieved=goal_achieved)

    def get_obs(self):
        qp = self.data.qpos.ravel()
        obj_vel = self.data.qvel[-6:].ravel()
        obj_pos = self.data.xpos[self.obj_bid].ravel()
        desired_pos = self.data.site_xpos[self.eps_ball_sid].ravel()
        obj_orien = (self.data.site_xpos[self.obj_t_sid] - self.data.site_xpos[self.obj_b_sid]) / self.pen_length
        desired_orien = (self.data.site_xpos[self.tar_t_sid] - self.data.site_xpos[self.tar_b_sid]) / self.tar_length
        return np.concatenate([qp[:-6], obj_pos, obj_vel, obj_orien, desired_orien, obj_pos - desired_pos, obj_orien - desired_orien])

    def reset_model(self):
        qp = self.init_qpos.copy()
        qv = self.init_qvel.copy()
        self.set_state(qp, qv)
        desired_orien = np.zeros(3)
        desired_orien[0] = self.np_random.uniform(low=-1, high=1)
        desired_orien[1] = self.np_random.uniform(low=-1, high=1)
        self.model.body_quat[self.target_obj_bid] = euler2quat(desired_orien)
        mujoco.mj_forward(self.model, self.data)
        return self.get_obs()

    def get_env_state(self):
        qp = self.data.qpos.ravel().copy()
        qv = self.data.qvel.ravel().copy()
        desired_orien = self.model.body_quat[self.target_obj_bid].ravel().copy()
        return dict(qpos=qp, qvel=qv, desired_orien=desired_orien)

    def set_env_state(self, state_dict):
        qp = state_dict['qpos']
        qv = state_dict['qvel']
        desired_orien = state_dict['desired_orien']
        self.set_state(qp, qv)
        self.model.body_quat[self.target_obj_bid] = desired_orien
        mujoco.mj_forward(self.model, self.data)


# --- relocate_v0.py -----------------------------------------------------------------------------
class RelocateEnvV0(MujocoEnv):
    def __init__(self, model_dir, seed):
        self.target_obj_sid = 0
        self.S_grasp_sid = 0
        self.obj_bid = 0
        MujocoEnv.__init__(self, model_dir + '/adroit_relocate.xml', 5, seed)
        self.set_v0_gains()
        self.target_obj_sid = self.name2id(SITE, 'target')
        self.S_grasp_sid = self.name2id(SITE, 'S_grasp')
        self.obj_bid = self.name2id(BODY, 'Object')
        self.set_act_range()

    def step(self, a):
        a = self.scale(a)
        self.do_simulation(a, self.frame_skip)
        ob = self.get_obs()
        obj_pos = self.data.xpos[self.obj_bid].ravel()
        palm_pos = self.data.site_xpos[self.S_grasp_sid].ravel()
        target_pos = self.data.site_xpos[self.target_obj_sid].ravel()
        reward = -0.1 * np.linalg.norm(palm_pos - obj_pos)
        if obj_pos[2] > 0.04:
            reward += 1.0
            reward += -0.5 * np.linalg.norm(palm_pos - target_pos)
            reward += -0.5 * np.linalg.norm(obj_pos - target_pos)
        if ADD_BONUS_REWARDS:
            if np.linalg.norm(obj_pos - target_pos) < 0.1:
                reward += 10.0
            if np.linalg.norm(obj_pos - target_pos) < 0.05:
                reward += 20.0
        goal_achieved = True if np.linalg.norm(obj_pos - target_pos) < 0.1 else False
        return ob, reward, False, dict(goal_achieved=goal_achieved)

    def get_obs(self):
        qp = self.data.qpos.ravel()
        obj_pos = self.data.xpos[self.obj_bid].ravel()
        palm_pos = self.data.site_xpos[self.S_grasp_sid].ravel()
        target_pos = self.data.site_xpos[self.target_obj_sid].ravel()
        return np.concatenate([qp[:-6], palm_pos - obj_pos, palm_pos - target_pos, obj_pos - target_pos])

    def reset_model(self):
        qp = self.init_qpos.copy()
        qv = self.init_qvel.copy()
        self.set_state(qp, qv)
        self.model.body_pos[self.obj_bid, 0] = self.np_random.uniform(low=-0.15, high=0.15)
        self.model.body_pos[self.obj_bid, 1] = self.np_random.uniform(low=-0.15, high=0.3)
        self.model.site_pos[self.target_obj_sid, 0] = self.np_random.uniform(low=-0.2, high=0.2)
        self.model.site_pos[self.target_obj_sid, 1] = self.np_random.uniform(low=-0.2, high=0.2)
        self.model.site_pos[self.target_obj_sid, 2] = self.np_random.uniform(low=0.15, high=0.35)
        mujoco.mj_forward(self.model, self.data)
        return self.get_obs()

    def get_env_state(self):
        qp = self.data.qpos.ravel().copy()
        qv = self.data.qvel.ravel().copy()
        hand_qpos = qp[:30]
        obj_pos = self.data.xpos[self.obj_bid].ravel()
        palm_pos = self.data.site_xpos[self.S_grasp_sid].ravel()
        target_pos = self.data.site_xpos[self.target_obj_sid].ravel()
        return dict(hand_qpos=hand_qpos, obj_pos=obj_pos, target_pos=target_pos, palm_pos=palm_pos, qpos=qp, qvel=qv)

    def set_env_state(self, state_dict):
        qp = state_dict['qpos']
        qv = state_dict['qvel']
        obj_pos = state_dict['obj_pos']
        target_pos = state_dict['target_pos']
        self.set_state(qp, qv)
        self.model.body_pos[self.obj_bid] = obj_pos
        self.model.site_pos[self.target_obj_sid] = target_pos
        mujoco.mj_forward(self.model, self.data)


ENVS = dict(door=DoorEnvV0, hammer=HammerEnvV0, pen=PenEnvV0, relocate=RelocateEnvV0)


# --- mjrl's Gaussian MLP, mean action (eval mode), from a dapg-gaussian-mlp-v1 file ------------
class MeanPolicy:
    def __init__(self, path):
        with open(path) as f:
            p = json.load(f)
        self.in_shift, self.in_scale = np.array(p['in_shift']), np.array(p['in_scale'])
        self.out_shift, self.out_scale = np.array(p['out_shift']), np.array(p['out_scale'])
        self.layers = [(np.array(l['weight']), np.array(l['bias'])) for l in p['layers']]

    def mean(self, obs):
        h = (obs - self.in_shift) / (self.in_scale + 1e-8)
        for i, (w, b) in enumerate(self.layers):
            h = w @ h + b
            if i < len(self.layers) - 1:
                h = np.tanh(h)
        return h * self.out_scale + self.out_shift


def as_state(task, s):
    """A JSON state as mj_envs' state dict (numpy arrays; relocate's reset keys filled in)."""
    out = {k: np.array(v, dtype=np.float64) for k, v in s.items()}
    if task == 'relocate' and 'hand_qpos' not in s:
        # A relocate reset state (obj_pos, target_pos, optional qpos/qvel) applied as a reset:
        # the ball's body_pos and the target's site_pos, qpos/qvel at rest unless given.
        out.setdefault('qpos', np.zeros(36))
        out.setdefault('qvel', np.zeros(36))
    return out


def listed(state):
    return {k: np.asarray(v).tolist() for k, v in state.items()}


def main():
    req = json.load(sys.stdin)
    task = req['task']
    env = ENVS[task](req['model_dir'], req.get('seed', 0))
    answers = []
    for ep in req['episodes']:
        env.reset()
        env.set_env_state(as_state(task, ep['init']))
        obs = env.get_obs()
        out = dict(obs0=obs.tolist(), steps=[])
        policy = MeanPolicy(ep['expert']) if 'expert' in ep else None
        n = ep['steps'] if policy is not None else len(ep['actions'])
        restore = ep.get('restore')
        for t in range(n):
            if restore is not None and t == restore['after']:
                env.set_env_state(as_state(task, restore['state']))
                out['restored_obs'] = env.get_obs().tolist()
            a = policy.mean(obs) if policy is not None else np.array(ep['actions'][t], dtype=np.float64)
            obs, r, done, info = env.step(a)
            out['steps'].append(dict(obs=obs.tolist(), reward=float(r), goal=bool(info['goal_achieved']),
                                     done=bool(done), action=np.asarray(a).tolist()))
            if policy is not None and done:
                break
        out['final_state'] = listed(env.get_env_state())
        answers.append(out)
    json.dump(dict(episodes=answers, mujoco=mujoco.__version__), sys.stdout)


if __name__ == '__main__':
    main()
