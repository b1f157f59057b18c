"""A scripted geometric controller through task B: is the task flyable in our simulator?

Usage (repo root): PYTHONPATH=. python docs/diagnostics/scripted_flight.py <design> <speed m/s, 0 = hover> <curriculum c> <aim offset past the gate, m>
Prints the mean reward per step and crossed/missed/crash per episode over 1,024 episodes (warp, CPU)."""
import sys

import numpy as np
import torch

from hexdesign.design.build import build_airframe
from hexdesign.sim.config import *
from hexdesign.sim.simulator import Simulator
from tests.conftest import compose_obj

torch.set_num_threads(2)
design = sys.argv[1] if len(sys.argv) > 1 else "planar"
speed = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
c = compose_obj("inspect"); af = build_airframe(compose_obj("inspect",[f"design={design}"]).design, c.airframe).airframe
N = 1024
sim = Simulator([af], np.zeros(N, int), TaskConfig(), MotorConfig(), SimConfig(), seed=3)
cur=float(sys.argv[3]) if len(sys.argv)>3 else 1.0; sim.set_curriculum(cur); rsum=torch.zeros(N)
r = af.layout.positions - af.com; u = af.layout.axes; sp = af.layout.spins
A = np.zeros((6, af.n_motors))
for i in range(af.n_motors):
    A[:3, i] = u[i]; A[3:, i] = np.cross(r[i], u[i]) - sp[i] * af.c_q * u[i]
Ap = torch.tensor(np.linalg.pinv(A), dtype=torch.float32)
m, J = af.mass, torch.tensor(af.inertia, dtype=torch.float32)
tmin, tmax = af.k_f * af.speed_min_rps**2, af.k_f * af.speed_max_rps**2
def rotmat(q):  # x y z w
    x, y, z, w = q.unbind(-1)
    return torch.stack([1-2*(y*y+z*z), 2*(x*y-z*w), 2*(x*z+y*w), 2*(x*y+z*w), 1-2*(x*x+z*z), 2*(y*z-x*w), 2*(x*z-y*w), 2*(y*z+x*w), 1-2*(x*x+y*y)], -1).reshape(-1, 3, 3)
done_ep = torch.zeros(N, dtype=torch.bool); cr = torch.zeros(N); mi = torch.zeros(N); crash = torch.zeros(N, dtype=torch.bool)
for k in range(500):
    p, v, w, s = sim.pos, sim.vel, sim.omega, sim.gate
    R = rotmat(sim.quat)
    tgt = s.clone(); tgt[:, 0] += float(sys.argv[4])  # aim just beyond the gate centre
    e = tgt - p
    vdes = (0 if speed==0 else 1) * e / e.norm(dim=1, keepdim=True).clamp(min=1e-6) * torch.minimum(torch.full((N,1), speed), 3.0 * e.norm(dim=1, keepdim=True))
    a = 4.0 * (vdes - v) + torch.tensor([0, 0, 9.81])
    a[:, :2] = a[:, :2].clamp(-8, 8)
    zd = a / a.norm(dim=1, keepdim=True)
    thrust = m * (a * R[:, :, 2]).sum(1)
    xc = torch.tensor([1.0, 0, 0]).expand(N, 3)
    yd = torch.cross(zd, xc, dim=1); yd = yd / yd.norm(dim=1, keepdim=True); xd = torch.cross(yd, zd, dim=1)
    Rd = torch.stack([xd, yd, zd], -1)
    E = 0.5 * (Rd.transpose(1, 2) @ R - R.transpose(1, 2) @ Rd)
    er = torch.stack([E[:, 2, 1], E[:, 0, 2], E[:, 1, 0]], 1)
    alpha = -(120.0 * er + 18.0 * w)
    tau = alpha @ J.T + torch.cross(w, w @ J.T, dim=1)
    wrench = torch.cat([torch.zeros(N, 2), thrust[:, None], tau], 1)
    # thrust along body z for each motor: A's rows in the body frame, the force rows x,y dropped for planar
    T = (wrench @ Ap.T).clamp(tmin, tmax)
    n = (T / af.k_f).sqrt()
    act = 2 * (n - af.speed_min_rps) / (af.speed_max_rps - af.speed_min_rps) - 1
    sim.step(act)
    rsum += sim.reward
    new = sim.done & ~done_ep
    cr = torch.where(new, sim.ep_crossed, cr); mi = torch.where(new, sim.ep_missed, mi)
    crash |= new & sim.terminated.bool(); done_ep |= new
print('c', cur, 'mean reward/step %.4f' % (rsum.mean()/500), design, 'speed', speed, 'perf %.2f crossed %.2f missed %.2f crash %.3f' % ((cr - 10*mi).mean(), cr.mean(), mi.mean(), crash.float().mean()))
