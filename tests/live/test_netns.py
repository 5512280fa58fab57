"""``dataplane.in_netns``: what one process relies on to hold many nodes' sockets."""

from __future__ import annotations

import os
import socket
import subprocess
import threading

import pytest
from tests.live.conftest import needs_netns

pytestmark = needs_netns

ONLY_THERE = "10.99.0.1"  # an address that exists in the test namespace alone


def _thread_netns() -> int:
    return os.stat("/proc/thread-self/ns/net").st_ino


@pytest.fixture
def namespace(run_id):
    name = f"ugvemu-{run_id}-x"
    subprocess.run(["ip", "netns", "add", name], check=True)
    subprocess.run(["ip", "-n", name, "addr", "add", f"{ONLY_THERE}/32", "dev", "lo"], check=True)
    subprocess.run(["ip", "-n", name, "link", "set", "lo", "up"], check=True)
    yield name
    subprocess.run(["ip", "netns", "del", name], check=True)


def _bind_there(name: str) -> socket.socket:
    from ugvnet.live.dataplane import in_netns

    home = _thread_netns()
    with in_netns(name):
        assert _thread_netns() != home
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    assert _thread_netns() == home  # the thread is back
    sock.bind((ONLY_THERE, 0))  # the socket is not: the address is bindable there only
    return sock


def test_socket_stays_in_the_namespace_it_was_made_in(namespace):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as here:
        with pytest.raises(OSError):
            here.bind((ONLY_THERE, 0))
    _bind_there(namespace).close()


def test_threads_enter_namespaces_independently(namespace):
    """A thread's visit does not move another thread that is inside (nor the reverse)."""
    from ugvnet.live.dataplane import in_netns

    home = _thread_netns()
    main_inside = threading.Event()
    errors: list[BaseException] = []

    def visit() -> None:  # started at home, visits while the main thread is inside
        try:
            main_inside.wait(10.0)
            assert _thread_netns() == home
            _bind_there(namespace).close()
        except BaseException as exc:
            errors.append(exc)

    worker = threading.Thread(target=visit)
    worker.start()
    with in_netns(namespace):
        inside = _thread_netns()
        main_inside.set()
        worker.join()
        assert _thread_netns() == inside
    assert not errors
    assert inside != home and _thread_netns() == home


def test_a_missing_namespace_is_an_error_and_is_not_created(run_id):
    from ugvnet.live.dataplane import NETNS_DIR, in_netns

    name = f"ugvemu-{run_id}-absent"
    with pytest.raises(FileNotFoundError), in_netns(name):
        pass
    assert not os.path.exists(os.path.join(NETNS_DIR, name))
