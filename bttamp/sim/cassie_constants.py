"""Names in the menagerie ``agility_cassie`` model that bttamp looks up by name."""

ROBOT = "agility_cassie"
SCENE_ENTRY = "scene"
PELVIS_BODY = "cassie-pelvis"
IMU_SITE = "imu"
FLOOR_GEOM = "floor"
LEGS = ("left", "right")
FOOT_BODIES = ("left-foot", "right-foot")
# Motor order of the model's 10 actuators (ctrl is motor torque, N m; joint torque = gear * ctrl).
MOTORS = tuple(
    f"{leg}-{j}" for leg in LEGS for j in ("hip-roll", "hip-yaw", "hip-pitch", "knee", "foot")
)
# Passive spring joints (stiffness in the model) used for contact detection as on hardware.
SHIN_SPRINGS = ("left-shin", "right-shin")
HEEL_SPRINGS = ("left-heel-spring", "right-heel-spring")
# Encoders a real Cassie has: the 10 motor joints plus shin, tarsus (and foot) outputs.
ENCODER_JOINTS = MOTORS + tuple(f"{leg}-{j}" for leg in LEGS for j in ("shin", "tarsus"))
GYRO_SENSOR = "pelvis-angular-velocity"
ACCEL_SENSOR = "pelvis-linear-acceleration"
ORIENTATION_SENSOR = "pelvis-orientation"
HOME_KEY = "home"
