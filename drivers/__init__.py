from drivers.laser import LaserModel  # noqa: F401
from drivers.odometry import OdometryModel  # noqa: F401
from drivers.robot import MotionResult, SensorReading, SimulatedRobot  # noqa: F401
from drivers.world import World, WorldError  # noqa: F401
from drivers.world_files import bundled_world, bundled_world_names, load_world  # noqa: F401
