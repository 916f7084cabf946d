"""Motors, a servo and a drive: a four-wheeled cart drives itself across the ground.

    python examples/motors.py [--seconds 4] [--speed 2] [--png PATH] [--size 640x480] [--usd PATH]

Each wheel (a cylinder) hangs on a HingeConstraint about its axle whose Bullet motor turns it at
speed / radius with at most MOTOR_TORQUE; friction rolls the cart forward (+x) at ``--speed`` m/s
once the wheels stop slipping. A boom on the cart's back is held by a servo at BOOM_ANGLE above
the horizontal against gravity and the ride's jolts; a weight on a rail across the cart is held
mid-rail by a UsdPhysics-style drive (a spring-damper). Printed at the end: the cart's speed
against the target, the boom's angle against the servo's target, the weight's offset on its rail.
``--usd`` writes the run (the drive as a DriveAPI, the motors as warpbody:motor* attributes).
"""

import math

import numpy as np

import warpbody as wb
from _common import add_image_options, bounds, frame, parser as _parser

WHEEL_RADIUS = 0.3  # m
WHEEL_HALF_WIDTH = 0.08  # m
CHASSIS = (0.9, 0.12, 0.45)  # m, half extents
MOTOR_TORQUE = 40.0  # N m per wheel
BOOM = (0.5, 0.04, 0.04)  # m, half extents
BOOM_ANGLE = 0.6  # rad above the horizontal


def _turn(axis, angle):
    s = math.sin(angle / 2)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2))


def build(world, speed=2.0):
    """The cart on the ground; returns (chassis, wheels, hinges, boom, servo hinge, weight, rail)."""
    wb.scenes.ground(world)
    y = WHEEL_RADIUS + 0.02
    chassis = world.create_body(wb.Box(CHASSIS), mass=20.0, position=(0.0, y, 0.0), color=(0.2, 0.4, 0.8))
    wheel_rot = _turn((1.0, 0.0, 0.0), math.pi / 2)  # the cylinder's y onto the world's z
    wheels, hinges = [], []
    for x in (-0.6, 0.6):
        for z in (-(CHASSIS[2] + WHEEL_HALF_WIDTH + 0.02), CHASSIS[2] + WHEEL_HALF_WIDTH + 0.02):
            wheel = world.create_body(wb.Cylinder(WHEEL_RADIUS, WHEEL_HALF_WIDTH), mass=2.0, position=(x, y, z),
                                      rotation=wheel_rot, color=(0.15, 0.15, 0.15))
            # frame A's x (the hinge axis) along the wheel's own y, its axle; frame B where A is now
            hinge = wb.HingeConstraint(wheel, axis_a=(0.0, 1.0, 0.0), body_b=chassis)
            world.add_constraint(hinge, disable_collisions_between_linked_bodies=True)
            # rolling towards +x turns a wheel by -speed / r about +z: a's velocity relative to b
            hinge.set_motor(3, -speed / WHEEL_RADIUS * _axle_sign(wheel, hinge), MOTOR_TORQUE)
            wheels.append(wheel)
            hinges.append(hinge)
    # the boom: hinged at the cart's back on a z axle, held up by a servo
    pivot = np.array([-CHASSIS[0], y + CHASSIS[1], 0.0])
    c, s = math.cos(BOOM_ANGLE), math.sin(BOOM_ANGLE)
    boom = world.create_body(wb.Box(BOOM), mass=1.0, position=pivot + BOOM[0] * np.array([c, s, 0.0]),
                             rotation=_turn((0.0, 0.0, 1.0), BOOM_ANGLE), color=(0.9, 0.6, 0.1))
    servo = wb.HingeConstraint(boom, pivot_a=(-BOOM[0], 0.0, 0.0), axis_a=(0.0, 0.0, 1.0), body_b=chassis)
    world.add_constraint(servo, disable_collisions_between_linked_bodies=True)
    servo.set_motor(3, 1.0, 30.0)  # moves at up to 1 rad/s, holds with up to 30 N m
    servo.set_servo(3)
    servo.set_servo_target(3, 0.0)  # the frames were made at BOOM_ANGLE: hold the boom there
    # a weight on a rail along the cart, sprung to the rail's middle: the start pushes it back
    weight = world.create_body(wb.Box((0.08, 0.08, 0.08)), mass=2.0,
                               position=(0.3, y + CHASSIS[1] + 0.09, 0.0), color=(0.8, 0.2, 0.2))
    rail = wb.SliderConstraint(weight, None, chassis, lower=-0.4, upper=0.4)  # along the cart's x
    world.add_constraint(rail, disable_collisions_between_linked_bodies=True)
    rail.set_drive(0, stiffness=200.0, damping=20.0, target_position=0.0)
    return chassis, wheels, hinges, boom, servo, weight, rail


def _axle_sign(wheel, hinge):
    """+1 when the hinge axis (frame A's x, in the world) points along +z, else -1."""
    x_axis = wb.quat.rotate(wheel.rotation, wb.quat.rotate(hinge.frame_a.rotation, (1.0, 0.0, 0.0)))
    return 1.0 if x_axis[2] > 0 else -1.0


def weight_offset(chassis, weight):
    """[m] the weight along the cart's x, from the chassis' centre."""
    return wb.quat.rotate(wb.quat.conj(chassis.rotation), weight.position - chassis.position)[0]


def boom_angle(boom):
    """[rad] the boom's angle above the cart's deck (the chassis stays level)."""
    d = wb.quat.rotate(boom.rotation, (1.0, 0.0, 0.0))
    return math.atan2(d[1], d[0])


def run(seconds=4.0, speed=2.0, verbose=True, png=None, size=(640, 480), usd=None):
    """Drive for ``seconds``; returns (world, chassis, boom, the weight's offset from the rail's
    middle at the end [m], the most it was pushed back [m])."""
    world = wb.World(sleeping=False)
    chassis, wheels, hinges, boom, servo, weight, rail = build(world, speed)
    recorder = wb.UsdRecorder(world, usd) if usd else None
    home = weight_offset(chassis, weight)
    farthest = 0.0
    for k in range(int(round(seconds * 60))):
        world.step(1 / 60)
        farthest = min(farthest, weight_offset(chassis, weight) - home)
        if recorder and k % 2 == 0:
            recorder.record()
    if verbose:
        print(f"cart speed {chassis.linear_velocity[0]:.3f} m/s (target {speed:.3f}), "
              f"boom {math.degrees(boom_angle(boom)):.2f} deg (servo target {math.degrees(BOOM_ANGLE):.2f}), "
              f"weight {(weight_offset(chassis, weight) - home) * 100:.2f} cm off the rail's middle "
              f"(pushed back {-farthest * 100:.1f} cm at the start)")
    if png:
        cam = frame(*bounds([chassis, boom, *wheels]), *size)
        wb.save_png(wb.render(world, cam), png)
    if recorder:
        recorder.save()
    return world, chassis, boom, weight_offset(chassis, weight) - home, -farthest


def parser():
    ap = _parser(__doc__)
    ap.add_argument("--seconds", type=float, default=4.0, help="simulated time [s] (default 4)")
    ap.add_argument("--speed", type=float, default=2.0, help="the cart's target speed [m/s] (default 2)")
    ap.add_argument("--usd", metavar="PATH", help="write the run as a USD file")
    add_image_options(ap)
    return ap


def main(argv=None):
    a = parser().parse_args(argv)
    run(a.seconds, a.speed, png=a.png, size=a.size, usd=a.usd)
    for path in (a.png, a.usd):
        if path:
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
