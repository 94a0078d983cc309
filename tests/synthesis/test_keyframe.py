"""The keyframe push-recovery game: solver agreement, the realizability finding, DM, jit."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bttamp.synthesis import (
    BIG,
    GraphArena,
    KeyframeGameConfig,
    check_counterstrategy,
    check_spec_strategy,
    check_strategy,
    compile_spec,
    decision_maker,
    explain_counterstrategy,
    initial_memory,
    keyframe_spec,
    keyframe_step,
    random_feasibility,
    solve,
    steady_cells,
    synthesize_keyframe,
    velocity_rule,
)


def _checked(cfg, table):
    res = synthesize_keyframe(cfg, table)
    eg, sg = res.arena.goals()
    if res.realizable:
        check_strategy(res.arena, eg, sg, res.solution.strategy)
    return res


@pytest.mark.parametrize("variant, live", [("literal", False), ("a", True), ("c", True)])
def test_three_solvers_agree_on_a_tiny_game(variant, live):
    # 1 x 2 cells per axis: the bit-packed arena, the same arena as CSR lists, and the generic
    # dense compile of the slugs-style spec must give the same answer.
    cfg = KeyframeGameConfig.variant(variant, n_pos=1, n_vel=2, liveness=live, quiet_steps=1)
    table = random_feasibility(jax.random.key(1), cfg)
    res = _checked(cfg, table)
    eg, sg = res.arena.goals()
    ip, ix = res.arena.csr()
    g = solve(GraphArena(ip, ix, res.arena.is_sys, res.arena.init), eg, sg)
    assert np.array_equal(g.win, res.solution.win)
    c = compile_spec(keyframe_spec(cfg, table))
    sol = solve(c.arena, c.env_goals, c.sys_goals)
    assert sol.realizable == res.realizable
    if sol.realizable:
        check_spec_strategy(c, sol.strategy)


def test_realizability_finding_12_cells(capsys):
    # Literal thesis rules: unrealizable whatever the table (push to lateral fast, the velocity
    # needs two steps to reach zero, the next push lands on the second). Each variant fixes it.
    table = random_feasibility(jax.random.key(0), KeyframeGameConfig())
    lit = synthesize_keyframe(KeyframeGameConfig.variant("literal"), table)
    assert not lit.realizable
    text = explain_counterstrategy(lit)
    print(text)
    assert "fast" in text and "deadline missed" in text
    for v in ("a", "b", "c"):
        assert _checked(KeyframeGameConfig.variant(v), table).realizable, v
    assert capsys.readouterr().out.startswith("environment counter-strategy")


def test_finding_holds_for_an_all_feasible_table():
    # Even when every transition is TO-feasible the literal reading is unrealizable.
    cfg = KeyframeGameConfig.variant("literal", n_pos=1, n_vel=3)
    table = np.ones((3, 3, 2, 3, 3, 3, 3), bool)
    res = synthesize_keyframe(cfg, table)
    assert not res.realizable
    eg, sg = res.arena.goals()
    stats = check_counterstrategy(res.arena, eg, sg, res.solution.counter)
    assert stats["product_nodes"] > 0
    assert _checked(KeyframeGameConfig.variant("a", n_pos=1, n_vel=3), table).realizable


def test_finding_against_omega():
    pytest.importorskip("omega")
    from bttamp.synthesis._omega import omega_solve

    cfg0 = KeyframeGameConfig.variant("literal", n_pos=1, n_vel=3)
    table = random_feasibility(jax.random.key(2), cfg0, keep=0.9)
    for v in ("literal", "a"):
        cfg = KeyframeGameConfig.variant(v, n_pos=1, n_vel=3)
        ours = synthesize_keyframe(cfg, table).realizable
        assert ours == omega_solve(keyframe_spec(cfg, table), winning_set=False)["realizable"]
        assert ours == (v != "literal")


@pytest.fixture(scope="module")
def live12():
    cfg = KeyframeGameConfig.variant("a", liveness=True)
    table = random_feasibility(jax.random.key(0), cfg)
    res = _checked(cfg, table)
    assert res.realizable
    return cfg, table, res


def test_decision_maker_plans_to_steady_state(live12):
    cfg, table, res = live12
    ss, vel = steady_cells(cfg), velocity_rule(cfg)
    c = cfg.cells
    n_plans = 0
    for cs in range(c):
        for cl in range(c):
            plan, _ = decision_maker(res, cs, cl, 0, pushed=True)
            n_plans += 1
            # recovery within recovery_steps; from a steady keyframe the strategy may leave
            # steady state for up to recovery_steps keyframes
            assert len(plan) <= cfg.recovery_steps + bool(ss[cs, cl])
            assert ss[plan[-1]["next"][:2]]
            for step in plan:
                (a, b, f), (ns, nl, nf) = step["k"], step["next"]
                assert nf == 1 - f and vel[b, nl]
                assert table[a, b, f, ns, nl, step["length"], step["width"]]
            for s0, s1 in zip(plan, plan[1:], strict=False):
                assert s1["k"] == s0["next"]
                if s0["width"] != 1:  # small or large -> next small
                    assert s1["width"] == 0
    assert n_plans == c * c


def test_jitted_lookup_matches_host(live12):
    cfg, _, res = live12
    tb = jax.tree.map(jnp.asarray, res.tables)
    step = jax.jit(keyframe_step)
    rng = np.random.default_rng(0)
    mem_j = mem_h = initial_memory(res.tables)
    k = divmod(cfg.init_keyframe // 2, cfg.cells) + (1,)
    since = cfg.push_gap
    sizes = []
    for _ in range(40):
        push = bool(since >= cfg.push_gap and rng.random() < 0.5)
        if push:
            k = (int(rng.integers(cfg.cells)), int(rng.integers(cfg.cells)), k[2])
        act_j, mem_j = step(tb, mem_j, k[0], k[1], k[2], push)
        plan, mem_h = decision_maker(res, *k, mem=mem_h, pushed=push, max_steps=1)
        host = plan[0]
        assert [int(a) for a in act_j] == [*host["next"][:2], host["length"], host["width"]]
        assert [int(x) for x in mem_j] == [int(x) for x in mem_h]
        k = tuple(host["next"])
        since = 1 if push else since + 1
        sizes.append(step._cache_size())
    # the first call sees host scalars, later ones device arrays; then no more compiles
    assert sizes[-1] == sizes[1] <= 2


def test_table_shape_is_checked():
    with pytest.raises(ValueError, match="TO-feasibility table.*shape"):
        synthesize_keyframe(KeyframeGameConfig(), np.ones((12, 12, 2, 12, 12, 3), bool))


def test_indices_match_templates():
    # the game's own index arithmetic is the templates' (issue 4) keyframe_index layout
    templates = pytest.importorskip("bttamp.templates")
    cfg = KeyframeGameConfig()
    k = np.arange(cfg.n_keyframes)
    kf = templates.keyframe_from_index(k, cfg.cells, cfg.cells)
    c = cfg.cells
    assert np.array_equal(np.asarray(kf[0]), k // 2 // c)
    assert np.array_equal(np.asarray(kf[1]), k // 2 % c)
    assert np.array_equal(np.asarray(kf[2]), k % 2)
    assert templates.RIGHT == cfg.init_keyframe % 2 == 1
    assert np.array_equal(np.asarray(templates.keyframe_index(kf, c, c)), k)


@pytest.mark.parametrize("width_rule", [True, False])
def test_packed_operators_match_csr_lists(width_rule):
    # The bit-packed arena's cpre (witness words carried between calls, probes, whole-row and
    # sparse-word scans) and least-key successors against the same arena as CSR lists, on a
    # sequence of random sets: dense, sparse, concentrated in a few cells, shrinking.
    cfg = KeyframeGameConfig.variant("a", liveness=True, width_rule=width_rule)
    arena = synthesize_keyframe(cfg, random_feasibility(jax.random.key(3), cfg)).arena
    ip, ix = arena.csr()
    graph = GraphArena(ip, ix, arena.is_sys, arena.init)
    rng = np.random.default_rng(0)
    few_cells = np.isin(np.arange(arena.n) % arena.ns // (arena.ns // arena.c2), [3, 5])
    sets = [rng.random(arena.n) < p for p in (0.9, 0.5, 0.02, 0.002)] + [few_cells]
    z = np.ones(arena.n, bool)
    for _ in range(4):  # a shrinking sequence, as in a nu fixpoint
        z &= rng.random(arena.n) < 0.97
        sets.append(z.copy())
    for i, z in enumerate(sets):
        rows = None if i % 2 else rng.random(arena.n) < 0.6
        assert np.array_equal(arena.cpre(z, rows), graph.cpre(z, rows)), i
        if i == 3:  # witnesses are hints only: scrambled ones change nothing
            arena.witness[:] = rng.integers(0, arena.words, arena.witness.size)
    key = np.where(rng.random(arena.n) < 0.3, BIG, rng.integers(0, 6, arena.n))
    for sys in (True, False):
        a, g = arena.argmin_successor(key, sys), graph.argmin_successor(key, sys)
        assert np.array_equal(a >= 0, g >= 0)
        ok = a >= 0
        assert np.array_equal(key[a[ok]], key[g[ok]])  # ties may be broken differently
        src = np.flatnonzero(ok)
        assert all(a[v] in ix[ip[v] : ip[v + 1]] for v in src[:: max(1, src.size // 500)])
