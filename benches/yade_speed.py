# Bond updates per second of YADE's CPM model on a packing file, the
# figure `pericell bench --packing FILE --law yade-cpm` prints for pericell.
# Run by benches/yade_speed.sh; alone:
#   PACKING=examples/packing-2000.txt STEPS=500 yade -n -j1 -x benches/yade_speed.py
# (Debian: apt-get install yade; YADE 2023.02a.)
#
# The same cell and bond model as pericell's yade-cpm family with the
# bench's values: CpmMat(young 30e9, poisson 0.2, frictionAngle 0.5236,
# sigmaT 5e6, epsCrackOnset 1e-4, relDuctility 10, density 4800), bonds at
# I_r = 1.5 made in the first step, damping 0.2, dt = 0.4 of the P-wave
# step, uniaxial strain along x at 1/2e6 per step (as the bench). Timed
# twice, as the bench: the cell driven by a velocity gradient, then by
# Peri3dController (strain xx, the five other stresses zero). Prints one
# JSON line per case.
import json
import os
import time

from yade import utils

PACKING = os.environ['PACKING']
STEPS = int(os.environ.get('STEPS', '500'))
IR = 1.5
STRAIN_PER_STEP = 1.0 / 2e6


def load():
    """The spheres and the periodic cell of a SpherePack text file."""
    O.periodic = True
    mat = O.materials.append(CpmMat(young=30e9, poisson=0.2, frictionAngle=0.5236, sigmaT=5e6,
                                    epsCrackOnset=1e-4, relDuctility=10, density=4800))
    with open(PACKING) as f:
        for line in f:
            v = line.split()
            if line.startswith('##PERIODIC::'):
                a, b, c = (float(x) for x in v[1:4])
                O.cell.hSize = Matrix3(a, 0, 0, 0, b, 0, 0, 0, c)
            elif v and not line.startswith('#'):
                x = Vector3(float(v[0]), float(v[1]), float(v[2]))
                O.bodies.append(utils.sphere(x, float(v[3]), material=mat))


def engines(controller):
    cell_driver = []
    if controller:
        goal = STRAIN_PER_STEP * 10 * STEPS
        cell_driver = [Peri3dController(goal=Vector6(goal, 0, 0, 0, 0, 0), stressMask=0b111110,
                                        nSteps=10 * STEPS, maxStrainRate=1e12, label='p3d')]
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(aabbEnlargeFactor=IR, label='bo1')]),
        InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=IR, label='ig2')],
            [Ip2_CpmMat_CpmMat_CpmPhys()],
            [Law2_ScGeom_CpmPhys_Cpm()],
        ),
        NewtonIntegrator(damping=0.2),
    ] + cell_driver


def case(controller):
    O.reset()
    load()
    engines(controller)
    O.dt = 0.4 * utils.PWaveTimeStep()
    O.step()
    bo1.aabbEnlargeFactor = 1.0
    ig2.interactionDetectionFactor = 1.0
    if not controller:
        O.cell.velGrad = Matrix3(STRAIN_PER_STEP / O.dt, 0, 0, 0, 0, 0, 0, 0, 0)
    bonds = sum(1 for i in O.interactions if i.isReal)
    t = time.time()
    O.run(STEPS, True)
    seconds = time.time() - t
    print(json.dumps(dict(code='yade', packing=PACKING, particles=len(O.bodies), bonds=bonds,
                          steps=STEPS, controller=controller, seconds=seconds,
                          bond_updates_per_second=bonds * STEPS / seconds)), flush=True)


case(False)
case(True)
