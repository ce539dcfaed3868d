import numpy as np
import pytest

from taichi_sph.errors import NeighbourError


def brute(x, support):
    d = np.linalg.norm(x[:, None] - x[None], axis=-1)
    return [np.nonzero(d[i] < support)[0] for i in range(len(x))]


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_given_random_set_with_edge_particles_when_built_then_lists_equal_brute_force(ti64, dim):
    from taichi_sph.neighbours import NeighbourGrid
    from taichi_sph.particles import ParticleState
    rng = np.random.default_rng(10 + dim)
    n = 500
    lo, hi = -np.ones(dim), 2 * np.ones(dim)
    x = rng.uniform(lo, hi, size=(n, dim))
    x[:8] = lo                      # on the low edge: first cell
    x[8:16] = hi - 1e-9             # on the high edge: last cell
    x[16:24, 0] = lo[0]
    x[24:32, -1] = hi[-1] - 1e-9
    h = 0.11
    ps = ParticleState(dim, n, with_stress=False)
    ps.from_numpy(x=x)
    grid = NeighbourGrid(dim, n, lo, hi, h, max_neighbours=300)
    grid.build(ps.x)
    got = grid.lists()
    want = brute(x, 2 * h)
    assert all(np.array_equal(a, b) for a, b in zip(got, want))
    # cached kernel values match the pair distances
    k = 0
    j = grid.nbr.to_numpy()[0, k]
    from taichi_sph.kernels import w_np
    assert grid.w.to_numpy()[0, k] == pytest.approx(w_np(np.linalg.norm(x[0] - x[j]), h, dim))


def test_given_particle_outside_domain_when_built_then_it_raises_naming_it(ti64):
    from taichi_sph.neighbours import NeighbourGrid
    from taichi_sph.particles import ParticleState
    x = np.linspace(0, 1, 20)[:, None].copy()
    x[7, 0] = 1.5
    ps = ParticleState(1, 20, with_stress=False)
    ps.from_numpy(x=x)
    grid = NeighbourGrid(1, 20, [0.0], [1.0], 0.05)
    with pytest.raises(NeighbourError, match="particle 7"):
        grid.build(ps.x)


def test_given_nan_position_when_built_then_it_raises(ti64):
    from taichi_sph.neighbours import NeighbourGrid
    from taichi_sph.particles import ParticleState
    x = np.random.default_rng(0).random((30, 2))
    x[3] = np.nan
    ps = ParticleState(2, 30, with_stress=False)
    ps.from_numpy(x=x)
    grid = NeighbourGrid(2, 30, [0, 0], [1, 1], 0.1)
    with pytest.raises(NeighbourError, match="particle 3"):
        grid.build(ps.x)


def test_given_overfull_support_when_built_then_it_raises_instead_of_dropping(ti64):
    from taichi_sph.neighbours import NeighbourGrid
    from taichi_sph.particles import ParticleState
    n = 100
    x = np.full((n, 2), 0.5) + np.random.default_rng(1).normal(scale=1e-3, size=(n, 2))
    ps = ParticleState(2, n, with_stress=False)
    ps.from_numpy(x=x)
    grid = NeighbourGrid(2, n, [0, 0], [1, 1], 0.05, max_neighbours=32)
    with pytest.raises(NeighbourError, match="max_neighbours=32"):
        grid.build(ps.x)


def test_given_lattice_spacing_when_sized_then_twice_the_lattice_fits_and_a_squeeze_raises(ti64):
    from taichi_sph.neighbours import NeighbourGrid
    from taichi_sph.particles import ParticleState
    dp, h = 0.1, 0.125                       # kh = 2.5: 21 lattice neighbours in the support
    g = np.arange(-6, 7) * dp
    x = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    n = len(x)
    grid = NeighbourGrid(2, n, [-1, -1], [1, 1], h, dp=dp)
    assert grid.max_neighbours == int(2 * np.pi * 2.5 ** 2) + 8
    ps = ParticleState(2, n, with_stress=False)
    ps.from_numpy(x=x)
    grid.build(ps.x)
    assert grid.count.to_numpy().max() == 21
    # the same lattice squeezed to 0.6 of its spacing: 2.8 times the neighbours, over capacity
    ps.from_numpy(x=0.6 * x)
    with pytest.raises(NeighbourError, match=f"max_neighbours={grid.max_neighbours}"):
        grid.build(ps.x)
    with pytest.raises(NeighbourError, match="dp=0"):
        NeighbourGrid(2, n, [-1, -1], [1, 1], h, dp=0.0)
