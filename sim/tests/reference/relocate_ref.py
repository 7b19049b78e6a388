# Reference values for sim/tests/relocate.rs, from MuJoCo's own Python binding (3.17.0) and a
# line-by-line reimplementation of mj_envs relocate-v0 step/reset/obs/reward.
# Regenerate:  python3 -m venv /tmp/mj && /tmp/mj/bin/pip install mujoco==3.17.0 numpy &&
#   /tmp/mj/bin/python sim/tests/reference/relocate_ref.py .deps/adroit sim/policies > sim/tests/reference/relocate-ref.json
import mujoco, numpy as np, json, sys
m = mujoco.MjModel.from_xml_path(sys.argv[1] + '/adroit_relocate.xml')
d = mujoco.MjData(m)
def aid(n): return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
m.actuator_gainprm[aid('A_WRJ1'):aid('A_WRJ0')+1,:3] = [10,0,0]
m.actuator_biasprm[aid('A_WRJ1'):aid('A_WRJ0')+1,:3] = [0,-10,0]
m.actuator_gainprm[aid('A_FFJ3'):aid('A_THJ0')+1,:3] = [1,0,0]
m.actuator_biasprm[aid('A_FFJ3'):aid('A_THJ0')+1,:3] = [0,-1,0]
obj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, 'Object')
gs = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, 'S_grasp')
ts = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, 'target')
mid = m.actuator_ctrlrange.mean(1); rng = 0.5*(m.actuator_ctrlrange[:,1]-m.actuator_ctrlrange[:,0])
def obs():
    o=d.xpos[obj]; p=d.site_xpos[gs]; t=d.site_xpos[ts]
    return np.concatenate([d.qpos[:30], p-o, p-t, o-t])
def reset(op, tp, qpos=None):
    mujoco.mj_resetData(m,d)
    m.body_pos[obj]=op; m.site_pos[ts]=tp
    if qpos is not None: d.qpos[:]=qpos
    mujoco.mj_forward(m,d)
    return obs()
def step(a):
    a=np.clip(a,-1,1); d.ctrl[:]=mid+a*rng
    for _ in range(5): mujoco.mj_step(m,d)
    o=d.xpos[obj]; p=d.site_xpos[gs]; t=d.site_xpos[ts]
    r=-0.1*np.linalg.norm(p-o)
    if o[2]>0.04:
        r+=1.0; r-=0.5*np.linalg.norm(p-t); r-=0.5*np.linalg.norm(o-t)
    if np.linalg.norm(o-t)<0.1: r+=10
    if np.linalg.norm(o-t)<0.05: r+=20
    return obs(), r, bool(np.linalg.norm(o-t)<0.1)
out={}
out['dims']=dict(nq=m.nq,nv=m.nv,nu=m.nu,nbody=m.nbody,ngeom=m.ngeom)
o0=reset([0.1,-0.05,0.035],[-0.1,0.12,0.25])
res=[step(np.zeros(30)) for _ in range(3)]
out['A']=dict(obs0=o0.tolist(), obs=[r[0].tolist() for r in res], rew=[r[1] for r in res], goal=[r[2] for r in res])
q=np.zeros(36); q[32]=0.1
o0=reset([0.0,0.0,0.035],[0.02,0.03,0.16],q)
res=[step(np.zeros(30)) for _ in range(2)]
out['B']=dict(obs0=o0.tolist(), obs=[r[0].tolist() for r in res], rew=[r[1] for r in res], goal=[r[2] for r in res])
o0=reset([-0.05,0.1,0.035],[0.1,0.0,0.2])
res=[]
for t in range(40):
    a=np.array([1.5*np.sin(0.1*t+i) for i in range(30)])
    res.append(step(a))
out['C']=dict(obs=[res[-1][0].tolist()], rew=[sum(r[1] for r in res)], goal=[res[-1][2]], qpos=d.qpos.tolist(), qvel=d.qvel.tolist())
P=json.load(open(sys.argv[2] + '/dapg-relocate-v0-policy.json'))
W=[(np.array(l['weight']),np.array(l['bias'])) for l in P['layers']]
def pol(x):
    h=(x-np.array(P['in_shift']))/(np.array(P['in_scale'])+1e-8)
    h=np.tanh(W[0][0]@h+W[0][1]); h=np.tanh(W[1][0]@h+W[1][1]); return (W[2][0]@h+W[2][1])*np.array(P['out_scale'])+np.array(P['out_shift'])
for (op,tp) in [([0.1,-0.05,0.035],[-0.1,0.12,0.25]), ([0.2,-0.22,0.035],[-0.2,0.2,0.3])]:
    o=reset(op,tp); R=0; g=0
    for t in range(200):
        o,r,gg=step(pol(o)); R+=r; g+=gg
    out.setdefault('expert', []).append(dict(obj_pos=op, target_pos=tp, ret=R, goal_steps=int(g)))
json.dump(out, sys.stdout)
