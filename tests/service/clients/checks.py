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


def exit_status():
    """Prints the verdict ctest looks for; the script's exit status."""
    if failures:
        print("%d checks failed" % len(failures))
        return 1
    print("all checks passed")
    return 0
