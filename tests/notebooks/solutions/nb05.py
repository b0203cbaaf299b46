"""Reference solutions of notebook 05's exercises (read by ``sparsepose_lite.exercises``)."""


def cauchy_weight(x, c):
    """Exercise 1: rho = log((x/c)^2 / 2 + 1), psi = x / (c^2 ((x/c)^2 / 2 + 1)), w = psi / x."""
    return 1.0 / (c**2 * (0.5 * (x / c) ** 2 + 1.0))


def quaternion_loss(raw, q_gt):
    """Exercise 2: normalise, then the distance to the nearer of q_gt and -q_gt."""
    q = raw / raw.norm(dim=-1, keepdim=True)
    return ((q - q_gt).norm(dim=-1)).minimum((q + q_gt).norm(dim=-1))


def no_outliers(experiment):
    """Exercise 3: the experiment of section 4 with no outliers."""
    return experiment(n_outliers=0)
