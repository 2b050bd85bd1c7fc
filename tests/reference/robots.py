"""Third-party quadruped URDFs shipped by PyPI's example-robot-data, and the project's default robot."""
import os
import sysconfig

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ERD = os.path.join(sysconfig.get_paths()["purelib"], "cmeel.prefix", "share", "example-robot-data", "robots")

# name -> URDF path
THIRD_PARTY = {
    "anymal_c": os.path.join(ERD, "anymal_c_simple_description", "urdf", "anymal.urdf"),
    "solo12": os.path.join(ERD, "solo_description", "robots", "solo12.urdf"),
    "go1": os.path.join(ERD, "go1_description", "urdf", "go1.urdf"),
    "a1": os.path.join(ERD, "a1_description", "urdf", "a1.urdf"),
    "go2": os.path.join(ERD, "go2_description", "urdf", "go2.urdf"),
    "anymal_b": os.path.join(ERD, "anymal_b_simple_description", "robots", "anymal.urdf"),
    "hyq": os.path.join(ERD, "hyq_description", "robots", "hyq_no_sensors.urdf"),
}
DEFAULT = os.path.join(ROOT, "core", "src", "model", "default_robot.urdf")


def all_robots():
    out = {"default": DEFAULT}
    out.update(THIRD_PARTY)
    return out
