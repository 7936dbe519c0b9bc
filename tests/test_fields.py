"""The field pool (taiphero.kernels.fields): a field outlives its owner only in the pool,
comes back zeroed, is never shared by two living owners, and a simulation built on a
previous one's fields gives exactly that simulation's results."""

import gc
import tomllib

import numpy as np
import taichi as ti

from taiphero.core import backend
from taiphero.kernels import fields
from tests.golden import world_digest
from tests.test_sim import SMALL


class Owner:
    pass


def test_a_field_is_reused_zeroed_once_its_owner_is_gone_and_never_while_it_lives():
    backend.init()
    shape = (3, 2, 5)  # a shape no other test asks for
    first = Owner()
    f = fields.field(first, ti.f32, shape)
    assert np.all(f.to_numpy() == 0)
    f.fill(7.5)
    second = Owner()
    g = fields.field(second, ti.f32, shape)
    assert g is not f and np.all(g.to_numpy() == 0)
    other_kind = fields.field(second, ti.i32, shape)  # same shape, another dtype
    assert other_kind is not f
    del first
    fields.reclaim()
    third = Owner()
    h = fields.field(third, ti.f32, shape)
    assert h is f
    assert np.all(h.to_numpy() == 0)
    assert fields.field(third, ti.f32, shape) is not h  # h is taken


def test_struct_fields_come_back_zeroed_too():
    backend.init()
    members = {"key": ti.i64, "stamp": ti.i32}
    shape = (2, 3, 7)
    owner = Owner()
    s = fields.struct_field(owner, members, shape)
    s.fill(3)
    del owner
    gc.collect()
    holder = Owner()
    again = fields.struct_field(holder, members, shape)
    assert again is s
    assert all(np.all(v == 0) for v in again.to_numpy().values())


def test_a_simulation_on_a_previous_ones_fields_gives_its_results():
    from taiphero.core.config import from_dict
    from taiphero.foraging.sim import ForagingSim

    scenario = from_dict(tomllib.loads(SMALL), "small.toml")

    def run():
        sim = ForagingSim(scenario, seeds=[4, 9])
        sim.run(40.0)
        return sim, [world_digest(sim, b) for b in range(2)]

    first, want = run()
    used = {id(first.drive.amcl.particles), id(first.drive.amcl._spare),
            id(first.pheromone.central), id(first.pheromone.local)}
    del first
    second, got = run()
    now = {id(second.drive.amcl.particles), id(second.drive.amcl._spare),
           id(second.pheromone.central), id(second.pheromone.local)}
    assert now == used  # the same fields, with their compiled kernels
    assert got == want
