"""Deterministic sample values for every guide_msgs message type.

Both sides of the DDS round-trip test build the same samples from the same
seed, so the receiver can compare field by field without any side channel.
"""

import random

import numpy as np

GUIDE_MSG_TYPES = ('WheelCommand', 'RobotMotion', 'HumanResponse', 'HppnState', 'EpisodeEvent')


def message_class(name):
    """Return the generated Python class of guide_msgs/msg/<name>."""
    import guide_msgs.msg

    return getattr(guide_msgs.msg, name)


def _value(type_name, rng):
    if type_name in ('double', 'float'):
        return rng.uniform(-1e3, 1e3)
    if type_name in ('uint8', 'octet'):
        return rng.randrange(0, 256)
    if type_name == 'uint32':
        return rng.randrange(0, 2 ** 32)
    if type_name == 'int32':
        return rng.randrange(-2 ** 31, 2 ** 31)
    if type_name == 'boolean':
        return rng.random() < 0.5
    if type_name == 'string':
        return ''.join(rng.choice('abcdefghijklmnopqrstuvwxyz0123456789_') for _ in range(8))
    raise ValueError(f'no sample rule for field type {type_name!r}')


def fill(msg, rng):
    """Fill every field of msg with random values drawn from rng; return msg."""
    for field, type_name in msg.get_fields_and_field_types().items():
        if type_name == 'std_msgs/Header':
            getattr(msg, field).stamp.sec = rng.randrange(0, 2 ** 31)
            getattr(msg, field).stamp.nanosec = rng.randrange(0, 10 ** 9)
            getattr(msg, field).frame_id = _value('string', rng)
        elif type_name.startswith('float[') or type_name.startswith('double['):
            size = len(getattr(msg, field))
            dtype = np.float32 if type_name.startswith('float[') else np.float64
            values = np.array([rng.uniform(-10.0, 10.0) for _ in range(size)], dtype=dtype)
            setattr(msg, field, values)
        elif type_name == 'float':
            setattr(msg, field, float(np.float32(_value(type_name, rng))))
        else:
            setattr(msg, field, _value(type_name, rng))
    return msg


def sample(name, seed):
    """Build the sample message of type name for seed."""
    return fill(message_class(name)(), random.Random(f'{name}:{seed}'))


def to_plain(msg):
    """Turn a message into nested dicts and lists of Python scalars."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return {field: to_plain(getattr(msg, field)) for field in msg.get_fields_and_field_types()}
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, (list, tuple)):
        return [to_plain(v) for v in msg]
    return msg
