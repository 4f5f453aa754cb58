"""rosbags objects of the bench's messages, for writing test bags."""

from mrfdct_ros.bags import make_typestore

T = make_typestore().types


def stamp(t_s):
    ns = int(round(t_s * 1e9))
    return T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def header(t_s):
    return T['std_msgs/msg/Header'](stamp=stamp(t_s), frame_id='bench')


def measurement(k, t_s, clutch1_a, torque_nm, clutch2_a=0.0):
    """A BenchMeasurement of step k at t_s."""
    return T['mrfdct_interfaces/msg/BenchMeasurement'](
        header=header(t_s), sample_index=k, clutch1_current_a=clutch1_a,
        clutch2_current_a=clutch2_a, output_torque_nm=torque_nm, input_speed_rad_s=150.0,
        output_speed_rad_s=0.0, status=0)
