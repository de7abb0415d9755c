"""Flight-mode changes and arming, with the results ArduCopter gives.

SET_MODE is answered with a COMMAND_ACK whose command is SET_MODE's message id (11), as
ArduPilot does; MAV_CMD_DO_SET_MODE (4.x only) takes the same path. Only custom modes are
accepted (base_mode with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), anything else is DENIED.
Every refusal also says why in a STATUSTEXT.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.face import results
from sitl.face.outbox import Message, Outbox
from sitl.face.telemetry import Telemetry
from sitl.firmware import FirmwareProfile
from sitl.vehicle.vehicle import FORCE_ARM, FORCE_DISARM, Vehicle

M = mavlink


class ModeArming:
    def __init__(
        self, vehicle: Vehicle, firmware: FirmwareProfile, outbox: Outbox, telemetry: Telemetry
    ) -> None:
        self.v = vehicle
        self.fw = firmware
        self.out = outbox
        self.telemetry = telemetry

    def refuse(self, text: str) -> None:
        self.out.all(Telemetry.statustext(M.MAV_SEVERITY_CRITICAL, text))

    def set_mode(self, base_mode: int, custom_mode: int) -> int:
        """GCS_MAVLINK::_set_mode_common."""
        if not int(base_mode) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.refuse("Mode change denied: base_mode needs MAV_MODE_FLAG_CUSTOM_MODE_ENABLED")
            return results.DENIED
        before = self.v.mode
        reason = self.v.try_set_mode(int(custom_mode))
        if reason is not None:
            self.refuse(reason)
            return results.FAILED
        if self.v.mode is not before:
            self.out.all(self.telemetry.heartbeat())  # tell every GCS at once
        return results.ACCEPTED

    def handle_set_mode(self, link: int, msg: Message) -> None:
        result = self.set_mode(msg.base_mode, msg.custom_mode)
        self.out.to(
            link,
            M.MAVLink_command_ack_message(
                M.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            ),
        )

    def arm_disarm(self, param1: float, param2: float) -> int:
        """GCS_MAVLINK::handle_command_component_arm_disarm (3.3: its COMMAND_LONG case)."""
        if param1 == 1.0:
            reasons = self.v.try_arm(force=param2 == FORCE_ARM)
            for reason in reasons:
                self.refuse(reason)
            return results.FAILED if reasons else results.ACCEPTED
        if param1 == 0.0:
            refused = self.v.try_disarm(force=param2 == FORCE_DISARM)
            if refused is not None:
                self.refuse(refused)
                return self.fw.refused_disarm
            return results.ACCEPTED
        return results.UNSUPPORTED
