import socket

from uavfleet.core.ports import free_port, free_ports


def test_free_ports_are_distinct_and_bindable():
    ports = free_ports(5, socket.SOCK_DGRAM)
    assert len(set(ports)) == 5
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", ports[0]))


def test_free_port_of_each_kind_can_be_bound_by_that_kind():
    for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
        port = free_port(kind)
        with socket.socket(socket.AF_INET, kind) as s:
            s.bind(("127.0.0.1", port))
            assert s.getsockname()[1] == port
