"""Control routes: the lease, the emergency stop, device re-arm and device health.

Only technicians move hardware: every route here that changes the rig needs the ``technician``
role (403 otherwise); those other than the emergency stop also need the control lease (409).
Other engineers' control routes use :func:`require_control`.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Path, Request
from pydantic import BaseModel, Field
from tankside.server.security.auth import Principal, audit, client_of, current_user, require_role
from tankside.server.station import Station, get_station

router = APIRouter(prefix="/api")
technician = require_role("technician")
operator = require_role("technician", "admin")


def require_control(
    request: Request, p: Principal = Depends(technician), st: Station = Depends(get_station)
) -> Principal:
    """Dependency for routes that move hardware: a technician who holds the control lease."""
    if not st.lease.held_by(p.name):
        holder = st.lease.holder
        who = f"held by {holder.name}" if holder else "not taken"
        raise HTTPException(409, f"control is {who}; take control first")
    return p


class TakeRequest(BaseModel):
    handover: bool = False
    reason: str = Field(default="", max_length=500)


@router.get("/control")
def control_state(_: Principal = Depends(current_user), st: Station = Depends(get_station)) -> dict[str, Any]:
    """Who holds control, since when (Unix s)."""
    return st.lease.snapshot()


@router.post("/control/take")
def take_control(
    body: TakeRequest,
    request: Request,
    p: Principal = Depends(technician),
    st: Station = Depends(get_station),
) -> dict[str, Any]:
    """Take control; from another holder only with ``handover: true`` (logged with both names)."""
    previous = st.lease.take(p.name, handover=body.handover)  # LeaseConflict: 409 (server/error_handlers.py)
    if previous is not None:
        st.db.audit(p.name, "control.handover", target=previous, client=client_of(request), reason=body.reason)
        st.publish({"type": "alarm", "level": "info", "text": f"control handed over from {previous} to {p.name}"})
    else:
        st.db.audit(p.name, "control.take", client=client_of(request))
    st.publish({"type": "lease", **st.lease.snapshot()})
    return st.lease.snapshot()


@router.post("/control/release")
def release_control(
    request: Request, p: Principal = Depends(technician), st: Station = Depends(get_station)
) -> dict[str, Any]:
    """Give control back (409 if you do not hold it)."""
    if not st.lease.release(p.name):
        raise HTTPException(409, "you do not hold control")
    st.db.audit(p.name, "control.release", client=client_of(request))
    st.publish({"type": "lease", **st.lease.snapshot()})
    return st.lease.snapshot()


@router.post("/estop")
def emergency_stop(
    request: Request, p: Principal = Depends(technician), st: Station = Depends(get_station)
) -> dict[str, Any]:
    """Emergency stop: every device halts now, a recording ends aborted.  Any signed-in technician, lease or not.

    Answers 200 once the devices are stopped, even when the audit log cannot be written (disk full): that
    failure is reported separately (``audit_error``) and raised as an alarm."""
    result = st.estop(p.name)
    out: dict[str, Any] = {
        "stopped": result,
        "stopped_after_ms": {k: round(v, 2) for k, v in st.registry.last_stop_ms.items()},
    }
    why = audit(st.db, p.name, "estop", client=client_of(request), result=result)  # never raises
    if why:  # the stop has happened; a full disk must not turn it into an error
        out["audit_error"] = f"the e-stop was not written to the audit log: {why}"
    st.publish({"type": "alarm", "level": "error", "text": f"EMERGENCY STOP by {p.name}"})
    if "audit_error" in out:
        st.publish({"type": "alarm", "level": "error", "text": out["audit_error"]})
    if st.hub is not None:
        st.hub.check_health()
    return out


@router.post("/devices/rearm")
def rearm(
    request: Request, p: Principal = Depends(require_control), st: Station = Depends(get_station)
) -> dict[str, Any]:
    """Leave the emergency stop: re-arm every stopped device (control holder only)."""
    st.rearm()
    st.db.audit(p.name, "devices.rearm", client=client_of(request))
    if st.hub is not None:
        st.hub.check_health()
    return {"devices": st.registry.health()}


@router.get("/devices")
def devices(_: Principal = Depends(current_user), st: Station = Depends(get_station)) -> dict[str, Any]:
    """Health of every device."""
    return {"devices": st.registry.health()}


@router.get("/alarms")
def alarms(_: Principal = Depends(current_user), st: Station = Depends(get_station)) -> dict[str, Any]:
    """The most recent alarms (newest last)."""
    return {"alarms": list(st.hub.alarms) if st.hub else []}


@router.post("/alarms/{alarm_id}/ack")
def ack_alarm(
    alarm_id: int = Path(ge=1, le=2**63 - 1), p: Principal = Depends(operator), st: Station = Depends(get_station)
) -> dict[str, Any]:
    """Acknowledge an alarm (technician or admin; no lease needed): every page shows who and when."""
    got = st.hub.ack(alarm_id, p.name) if st.hub is not None else None
    if got is None:
        raise HTTPException(404, f"alarm {alarm_id} is not among the last {st.hub.alarms.maxlen if st.hub else 0} kept")
    audit(st.db, p.name, "alarm.ack", target=str(alarm_id), text=got["text"])  # never raises
    return got
