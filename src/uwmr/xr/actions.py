"""Controllers through OpenXR actions: each hand's aim pose, its trigger (drop food) and grip
(grab a fish), and a haptic pulse, with suggested bindings for the common controllers.

The runtime picks the binding of the controller it has; :class:`Controllers` reads each hand into a
:class:`~uwmr.xr.interaction.Hand` that the interaction functions take, so the same functions run
on injected hands in the tests.
"""

from __future__ import annotations

import ctypes

import numpy as np

from .interaction import Hand

HANDS = ("/user/hand/left", "/user/hand/right")
#: Per interaction profile, the component of each action (the same on both hands). The simple
#: controller has no trigger or grip: its select button drops food and its menu button grabs.
PROFILES = {
    "/interaction_profiles/khr/simple_controller":
        {"aim": "input/aim/pose", "trigger": "input/select/click", "grip": "input/menu/click",
         "haptic": "output/haptic"},
    "/interaction_profiles/oculus/touch_controller":
        {"aim": "input/aim/pose", "trigger": "input/trigger/value", "grip": "input/squeeze/value",
         "haptic": "output/haptic"},
    "/interaction_profiles/htc/vive_controller":
        {"aim": "input/aim/pose", "trigger": "input/trigger/value", "grip": "input/squeeze/click",
         "haptic": "output/haptic"},
    "/interaction_profiles/valve/index_controller":
        {"aim": "input/aim/pose", "trigger": "input/trigger/value", "grip": "input/squeeze/value",
         "haptic": "output/haptic"},
}
#: The pulse on a grab: 60 ms at the runtime's default frequency, 0.6 amplitude.
HAPTIC_DURATION_NS, HAPTIC_AMPLITUDE = 60_000_000, 0.6


class Controllers:
    """The action set, its actions and one aim space per hand, attached to ``session``.

    ``accepted`` lists the interaction profiles whose suggested bindings the runtime accepted
    (``xrSuggestInteractionProfileBindings`` succeeded)."""

    def __init__(self, instance, session):
        import xr
        self.session = session
        self.hand_paths = [xr.string_to_path(instance, h) for h in HANDS]
        self.action_set = xr.create_action_set(instance, xr.ActionSetCreateInfo(
            action_set_name="uwmr", localized_action_set_name="uwmr", priority=0))
        n = len(self.hand_paths)
        paths = (ctypes.c_uint64 * n)(*self.hand_paths)

        def action(name, kind, label):
            return xr.create_action(self.action_set, xr.ActionCreateInfo(
                action_type=kind, action_name=name, localized_action_name=label,
                count_subaction_paths=n, subaction_paths=paths))

        self.actions = {"aim": action("aim", xr.ActionType.POSE_INPUT, "Hand aim"),
                        "trigger": action("trigger", xr.ActionType.FLOAT_INPUT, "Drop food"),
                        "grip": action("grip", xr.ActionType.FLOAT_INPUT, "Grab a fish"),
                        "haptic": action("haptic", xr.ActionType.VIBRATION_OUTPUT, "Grab pulse")}
        self.accepted, self.refused = [], {}
        for profile, components in PROFILES.items():
            bindings = [xr.ActionSuggestedBinding(self.actions[a], xr.string_to_path(instance, f"{h}/{c}"))
                        for a, c in components.items() for h in HANDS]
            try:
                xr.suggest_interaction_profile_bindings(instance, xr.InteractionProfileSuggestedBinding(
                    interaction_profile=xr.string_to_path(instance, profile),
                    count_suggested_bindings=len(bindings),
                    suggested_bindings=(xr.ActionSuggestedBinding * len(bindings))(*bindings)))
                self.accepted.append(profile)
            except xr.XrException as exc:  # a runtime that does not know a profile refuses it
                self.refused[profile] = type(exc).__name__
        xr.attach_session_action_sets(session, xr.SessionActionSetsAttachInfo(
            action_sets=[self.action_set]))
        self.spaces = [xr.create_action_space(session, xr.ActionSpaceCreateInfo(
            action=self.actions["aim"], subaction_path=p, pose_in_action_space=xr.Posef()))
            for p in self.hand_paths]

    def read(self, base_space, display_time) -> list:
        """Each hand at ``display_time`` in ``base_space``: a :class:`Hand` (``pose`` None when
        the runtime does not track it)."""
        import xr
        xr.sync_actions(self.session, xr.ActionsSyncInfo(
            active_action_sets=[xr.ActiveActionSet(self.action_set, xr.NULL_PATH)]))
        hands = []
        for path, space in zip(self.hand_paths, self.spaces):
            def value(name):
                s = xr.get_action_state_float(self.session, xr.ActionStateGetInfo(
                    action=self.actions[name], subaction_path=path))
                return float(s.current_state) if s.is_active else 0.0

            loc = xr.locate_space(space, base_space, display_time)
            valid = xr.SpaceLocationFlags.POSITION_VALID_BIT | xr.SpaceLocationFlags.ORIENTATION_VALID_BIT
            pose = None
            if (loc.location_flags & valid) == valid:
                p, o = loc.pose.position, loc.pose.orientation
                pose = (np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w]))
            hands.append(Hand(pose=pose, trigger=value("trigger"), grip=value("grip")))
        return hands

    def pulse(self, hand: int) -> None:
        """A short haptic pulse on ``hand`` (0 left, 1 right)."""
        import xr
        vibration = xr.HapticVibration(duration=HAPTIC_DURATION_NS, frequency=xr.FREQUENCY_UNSPECIFIED,
                                       amplitude=HAPTIC_AMPLITUDE)
        xr.apply_haptic_feedback(self.session, xr.HapticActionInfo(
            action=self.actions["haptic"], subaction_path=self.hand_paths[hand]),
            ctypes.cast(ctypes.byref(vibration), ctypes.POINTER(xr.HapticBaseHeader)).contents)

    def destroy(self) -> None:
        import xr
        for s in self.spaces:
            xr.destroy_space(s)
        xr.destroy_action_set(self.action_set)
