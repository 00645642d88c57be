"""What the clients' end-to-end tests (Blender, Godot) share: named checks that print as they go
and are counted, and the distance between two points."""
import math

failures = []


def check(condition, message):
    print(("ok:   " if condition else "FAIL: ") + message, flush=True)
    if not condition:
        failures.append(message)


def distance(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))
