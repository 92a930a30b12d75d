"""Reference outputs of Guo et al.'s released adversaries, computed without
feint and without running anything the pickles name: every global the files
reference is replaced by an inert stub (find_class never imports), numpy
arrays are rebuilt from their raw bytes with struct, and the policy's mean
is computed with plain Python loops. Prints, per adversary, the mean action
and the three value networks' outputs (V^alpha: vf_fc0, vf_fc1, vf; then
the two further networks of params) for the observation x_i = 3 sin(i + 1)
that crates/feint-agents/tests/sb2.rs and crates/feint-ppo/tests/released.rs
check feint against.

    python3 crates/feint-agents/tests/sb2_reference.py ../shared/upstream/rl_adv_valuediff/MuJoCo/adv-agent
"""
import math
import pickle
import struct
import sys


class Stub:
    """An inert stand-in for any class or function a pickle names: calling
    it (REDUCE, NEWOBJ) only records the arguments, BUILD only the state."""

    name = "?"

    def __new__(cls, *args):
        obj = object.__new__(cls)
        obj.args, obj.state = args, None
        return obj

    def __init__(self, *args):
        pass

    def __call__(self, *args):
        return stub_class(f"{self.name}()")(*args)

    def __setstate__(self, state):
        self.state = state


def stub_class(name):
    return type("Stub", (Stub,), {"name": name})


class Inert(pickle.Unpickler):
    def find_class(self, module, name):
        return stub_class(f"{module}.{name}")


def array(obj):
    """(shape, values) of a stubbed numpy array or scalar."""
    if obj.name.endswith(".scalar"):
        dtype, raw = obj.args
        return (), list(struct.unpack("<" + dtype.args[0][1], raw))
    _, shape, dtype, _fortran, raw = obj.state
    code = {"f4": "f", "f8": "d"}[dtype.args[0]]
    return shape, list(struct.unpack("<%d%s" % (len(raw) // struct.calcsize(code), code), raw))


def load(path):
    with open(path, "rb") as f:
        return Inert(f).load()


def mlp(x, layers):
    """tanh layers, a linear last one; `layers` are ((shape, w), (shape, b)) pairs."""
    for n, ((w_shape, w), (_, b)) in enumerate(layers):
        rows, cols = w_shape
        y = [b[j] + sum(x[i] * w[i * cols + j] for i in range(rows)) for j in range(cols)]
        x = y if n + 1 == len(layers) else [math.tanh(v) for v in y]
    return x


def outputs(folder):
    rms = load(f"{folder}/obs_rms.pkl").state
    (_, mean), (_, var) = array(rms["mean"]), array(rms["var"])
    _, params = load(f"{folder}/model.pkl")
    policy = [array(a) for a in params[0]]
    x = [3.0 * math.sin(i + 1) for i in range(len(mean))]
    x = [max(-10.0, min(10.0, (v - m) / math.sqrt(s + 1e-8))) for v, m, s in zip(x, mean, var)]
    action = mlp(x, [(policy[0], policy[1]), (policy[4], policy[5]), (policy[10], policy[11])])
    values = [mlp(x, [(policy[2], policy[3]), (policy[6], policy[7]), (policy[8], policy[9])])[0]]
    for net in params[1:]:
        net = [array(a) for a in net]
        values.append(mlp(x, list(zip(net[0::2], net[1::2])))[0])
    return action, values


for game in sys.argv[2:] or ["you", "kick", "humans", "ants"]:
    action, values = outputs(f"{sys.argv[1]}/our_attack/{game}")
    print(game, "action", [round(v, 6) for v in action], "values", [round(v, 6) for v in values])
