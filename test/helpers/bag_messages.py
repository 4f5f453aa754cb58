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


def slow_bag(path, n=300_000):
    """Temperatures with frame ids of 100 lengths, so the read takes seconds.

    That is too many layouts for the vectorised decoder: rosbags decodes them one by one.
    """
    from mrfdct_ros.bags import make_typestore
    from mrfdct_ros.bags.writer import BagWriter

    typestore = make_typestore()
    types = typestore.types
    raws = [bytes(typestore.serialize_cdr(types['sensor_msgs/msg/Temperature'](
        header=types['std_msgs/msg/Header'](stamp=types['builtin_interfaces/msg/Time'](
            sec=0, nanosec=0), frame_id='x' * j), temperature=float(j), variance=0.0),
        'sensor_msgs/msg/Temperature')) for j in range(100)]
    with BagWriter(path) as bag:
        for k in range(n):
            bag.write('/temperature', 'sensor_msgs/msg/Temperature', 10**9 + k * 10**6,
                      raws[k % 100])
