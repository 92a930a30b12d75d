"""Checks behind the Figure S8 diagnosis, on a recording of `feint analyze`
(its activations.safetensors): the share of the activations' variance between
opponents and between 10-step phases of the game, the cross-game
10-nearest-neighbour accuracy of the opponent label per phase, and, with scikit-learn's
t-SNE as an independent implementation, the cross-game 10-nearest-neighbour
accuracy of the opponent label in the picture at perplexity 30 and 250.

    python check.py ANALYSIS_DIR/activations.safetensors
(needs numpy, safetensors, scikit-learn)
"""
import sys

import numpy as np
from safetensors.numpy import load_file
from sklearn.manifold import TSNE
from sklearn.neighbors import KNeighborsClassifier

d = load_file(sys.argv[1])
X, episode, opponent, step = d["activations"], d["episode"], d["opponent"], d["step"]
mean = X.mean(0)
total = X.var(0).sum()


def between(groups):
    return sum((groups == g).mean() * ((X[groups == g].mean(0) - mean) ** 2).sum() for g in np.unique(groups)) / total


print(f"variance between opponents {between(opponent):.3f}, between 10-step phases {between(np.minimum(step // 10, 30)):.3f}")


def accuracy(Z, y, e):
    """Balanced accuracy: odd-numbered games classified by the even-numbered games' steps."""
    train, test = e % 2 == 0, e % 2 == 1
    p = KNeighborsClassifier(10).fit(Z[train], y[train]).predict(Z[test])
    return np.mean([np.mean(p[y[test] == k] == k) for k in np.unique(y)])


for lo, hi in [(0, 25), (25, 50), (50, 100), (100, 200)]:
    m = (step >= lo) & (step < hi)
    print(f"steps {lo}-{hi - 1}: opponent accuracy in the activations {accuracy(X[m], opponent[m], episode[m]):.3f}")

rng = np.random.default_rng(0)
idx = rng.choice(len(X), 4000, replace=False)
for perplexity in (30, 250):
    Z = TSNE(perplexity=perplexity, init="random", random_state=0).fit_transform(X[idx])
    print(f"perplexity {perplexity}: opponent accuracy in the activations {accuracy(X[idx], opponent[idx], episode[idx]):.3f}, "
          f"in the picture {accuracy(Z, opponent[idx], episode[idx]):.3f}")
