"""The random stable plant of the bench problem random_m2_n100_tight (4 states, 2 inputs, 2 outputs).

Drawn by :func:`mpcgen.bench.scaling.random_plant` with
``numpy.random.default_rng([0, 2, 100, 13])`` and written out once, so the
problem does not depend on numpy's generator.
"""

from mpcgen import ModelBuilder

A = [[0.6388903561844013, -0.366556033087363, 0.2783596989872978, 0.1798788500341334], [0.33302738277573646, 0.5413044810512745, -0.2754043845440295, 0.23372332402571772], [-0.3275172695656145, 0.056024489497828324, 0.49260763544726527, 0.34991877654353043], [-0.16133520558288683, -0.322303174172901, -0.28198893314907664, 0.4149371146969673]]
B = [[0.1345893287258037, -1.833037848715596], [-0.5408709634060801, -0.02691444745601368], [1.8114254440772661, -1.5828773494682704], [0.1518195526612394, -0.7766507181900789]]
C = [[-0.13770505634971042, 0.8257150326911112, 1.4172019734964825, -2.3723884398496105], [-0.8332180631676466, -0.705221834803104, 0.6598435351908963, 0.7498940227821264]]


def make_model():
    b = ModelBuilder("random_m2", time="discrete", Ts=1.0)
    x = [b.state(f"x{i}") for i in range(4)]
    u = [b.input(f"u{j}") for j in range(2)]
    b.dynamics(**{f"x{i}": sum(A[i][j] * x[j] for j in range(4)) + sum(B[i][k] * u[k] for k in range(2))
                  for i in range(4)})
    for r in range(2):
        b.output(f"y{r}", sum(C[r][j] * x[j] for j in range(4)))
    b.operating_point(fixed={f"u{j}": 0.0 for j in range(2)}, solve={f"x{i}": 0.0 for i in range(4)})
    return b.build()
