"""The private rclpy APIs the project relies on, each behind one function (and nowhere else).

rclpy (Jazzy, the PyPI wheels of ``requirements.txt``) gives no public way to do these:

* :func:`wait_set` - the C ``WaitSet`` of ``rclpy.impl.implementation_singleton``: the
  lockstep poller (:mod:`clutch_ros.lockstep`) waits on its own ``rcl`` wait set and takes
  the ready messages itself, about 5x less CPU per message than an executor;
* :func:`take_message` - the C subscription handle's ``take_message`` (what the executor
  calls), for that poller;
* :func:`take_request` - the C service handle's ``service_take_request`` (what the executor
  calls), so that poller serves the node's parameter services between lockstep steps (the
  response goes back through the public ``Service.send_response``);
* :func:`take_serialized_with_publisher` - ``rcl_take_serialized_message`` of ``librcl``
  (ctypes, on the subscription handle's ``pointer``): the raw bytes *and* the DDS gid of the
  writer that sent them (``rmw_message_info_t.publisher_gid``), which the Jazzy wheels'
  ``take_message`` leaves out of its message info; the input checks tell a foreign
  publisher on a control topic by it (:class:`clutch_ros.validate.PublisherGate`; the gid
  equals ``TopicEndpointInfo.endpoint_gid``);
* :func:`parameter_override` - ``Node._parameter_overrides``, the value rcl loaded for a
  parameter whose declaration rclpy refused (out of range), so the one-line error can name
  the offending value (:func:`clutch_ros.params.declare_blocks`).

Importing this module does not import rclpy (the node modules validate their parameter
files before they import it).  ``test/test_ros_private_api.py`` pins exactly the behaviour used here, so an rclpy upgrade
that changes one of them fails there, loudly, in one place.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
from typing import Any

__all__ = ["wait_set", "take_message", "take_request", "take_serialized_with_publisher", "parameter_override"]


def wait_set(context, n_subscriptions: int, n_guard_conditions: int, n_services: int = 0):
    """A C ``WaitSet`` for ``n_subscriptions`` subscriptions, ``n_guard_conditions`` guard
    conditions and ``n_services`` services (no timers, clients or events) on ``context`` (an
    rclpy Context).

    Used: ``clear_entities()``, ``add_subscription(sub.handle)``,
    ``add_guard_condition(gc.handle)``, ``add_service(srv.handle)``, ``wait(timeout_ns)`` and
    ``get_ready_entities("subscription" | "guard_condition" | "service")`` (a list of handle
    pointers).
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    return _rclpy.WaitSet(n_subscriptions, n_guard_conditions, 0, 0, n_services, 0, context.handle)


def take_request(srv) -> tuple[Any, Any] | None:
    """Take one waiting request from rclpy Service ``srv``: ``(request, header)`` for
    ``srv.send_response(response, header)``, or None if there is none."""
    with srv.handle:
        got = srv.handle.service_take_request(srv.srv_type.Request)
    if got is None or got[1] is None:
        return None
    return got


def take_message(sub) -> Any | None:
    """Take one waiting message from rclpy Subscription ``sub``, or None if there is none:
    the message (``bytes`` for a raw subscription), without its message info."""
    with sub.handle:
        got = sub.handle.take_message(sub.msg_type, sub.raw)
    return None if got is None else got[0]


class _Allocator(ctypes.Structure):          # rcutils_allocator_t
    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p), ("reallocate", ctypes.c_void_p),
                ("zero_allocate", ctypes.c_void_p), ("state", ctypes.c_void_p)]


class _Uint8Array(ctypes.Structure):          # rcutils_uint8_array_t = rcl_serialized_message_t
    _fields_ = [("buffer", ctypes.POINTER(ctypes.c_uint8)), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


class _Gid(ctypes.Structure):                 # rmw_gid_t (RMW_GID_STORAGE_SIZE 16 since Iron)
    _fields_ = [("implementation_identifier", ctypes.c_char_p), ("data", ctypes.c_uint8 * 16)]


class _MessageInfo(ctypes.Structure):         # rmw_message_info_t
    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64), ("reception_sequence_number", ctypes.c_uint64),
                ("publisher_gid", _Gid), ("from_intra_process", ctypes.c_bool)]


class _RawTake:
    """librcl's ``rcl_take_serialized_message`` with one reusable buffer (nodes take on one thread)."""

    def __init__(self):
        rcl = self._load("librcl.so")
        rcutils = self._load("librcutils.so")
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Uint8Array), ctypes.c_size_t,
                                                    ctypes.POINTER(_Allocator)]
        self._alloc = rcutils.rcutils_get_default_allocator()
        self._buf = _Uint8Array()
        if rcutils.rcutils_uint8_array_init(ctypes.byref(self._buf), 4096, ctypes.byref(self._alloc)) != 0:
            raise RuntimeError("rcutils_uint8_array_init failed")
        self._info = _MessageInfo()
        take = rcl.rcl_take_serialized_message
        take.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Uint8Array), ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
        take.restype = ctypes.c_int32
        self._take = take
        self._args = (ctypes.byref(self._buf), ctypes.byref(self._info), None)

    @staticmethod
    def _load(name: str):
        # the copy rclpy has loaded already (found by soname), else the venv's / prefix's lib/
        try:
            return ctypes.CDLL(name, mode=os.RTLD_NOLOAD | ctypes.RTLD_GLOBAL)
        except OSError:
            return ctypes.CDLL(os.path.join(sys.prefix, "lib", name))

    def __call__(self, sub) -> tuple[bytes, bytes] | None:
        with sub.handle:
            rc = self._take(sub.handle.pointer, *self._args)
        if rc != 0:                 # RCL_RET_SUBSCRIPTION_TAKE_FAILED (401): nothing waiting
            if rc == 401:
                return None
            raise RuntimeError(f"rcl_take_serialized_message failed ({rc})")
        buf = self._buf
        return ctypes.string_at(buf.buffer, buf.buffer_length), bytes(self._info.publisher_gid.data)


_local = threading.local()        # one reusable take buffer per thread (several nodes may share a process)


def take_serialized_with_publisher(sub) -> tuple[bytes, bytes] | None:
    """Take one waiting message from the raw rclpy Subscription ``sub``: (CDR bytes, the
    writer's 16-byte DDS gid), or None if there is none."""
    take = getattr(_local, "take", None)
    if take is None:
        take = _local.take = _RawTake()
    return take(sub)


def parameter_override(node, name: str) -> Any | None:
    """The value rcl loaded for parameter ``name`` of ``node`` (``--params-file`` or ``-p``),
    or None if there is none."""
    override = node._parameter_overrides.get(name)
    return None if override is None else override.value
