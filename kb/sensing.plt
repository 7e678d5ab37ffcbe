:- begin_tests(kb_sensing).
:- use_module(sensing).
:- use_module(world).

setup :- declare_world(r_sense, [frame(park, xyz(0.3, 0, 0.4)), frame(pickup, xyz(0.45, -0.2, 0.025))]).
cleanup :- forget_world(r_sense).

readings(Touch, Width, Target, Arm, Facts) :-
    readings_terms(_{touching: Touch, gripper_width: Width, gripper_target: Target,
                     arm_position: Arm, parts: [["cube1", 0.45, -0.2, 0.025, 2.0],
                                                ["cube2", 0.6, 0.1, 0.02, 80.0]]}, Rs),
    interpret(r_sense, Rs, Facts).

test(readings_terms) :-
    readings_terms(_{touching: ["left"], gripper_width: 0.05, gripper_target: 0.04,
                     arm_position: [0.5, 0, 0.1], parts: [["p", 1, 2, 3, 4.5]]}, Rs),
    Rs == [finger_touch(left), gripper_width(0.05), gripper_target(0.04),
           arm_position(xyz(0.5, 0, 0.1)), part_pose(p, xyz(1, 2, 3), 4.5)].
test(holding_by_touch_and_width, [setup(setup), cleanup(cleanup)]) :-
    readings([left, right], 0.0509, 0.04, [0.4501, -0.2, 0.0251], Facts),
    memberchk(object_held, Facts),
    memberchk(arm = pickup, Facts),
    memberchk(hand_opening = 0.0509, Facts),
    \+ memberchk(clear_hand, Facts),
    \+ memberchk(touch_sensor_suspect, Facts).
test(touch_sensor_fails_width_still_tells, [setup(setup), cleanup(cleanup)]) :-
    readings([], 0.0509, 0.04, [0.4501, -0.2, 0.0251], Facts),
    memberchk(object_held, Facts),
    memberchk(touch_sensor_suspect, Facts).
test(empty_closed_hand_is_clear, [setup(setup), cleanup(cleanup)]) :-
    readings([], 0.0401, 0.04, [0.4501, -0.2, 0.0251], Facts),
    memberchk(clear_hand, Facts),
    \+ memberchk(object_held, Facts).
test(touch_on_a_wide_open_hand_holds_nothing, [setup(setup), cleanup(cleanup)]) :-
    readings([left, right], 0.08, 0.08, [0.3, 0, 0.4], Facts),
    memberchk(clear_hand, Facts),
    memberchk(arm = park, Facts).
test(arm_between_frames_is_a_position, [setup(setup), cleanup(cleanup)]) :-
    readings([], 0.08, 0.08, [0.4, 0.1, 0.3], Facts),
    memberchk(arm = xyz(0.4, 0.1, 0.3), Facts).
test(fallen_part_is_not_offered, [setup(setup), cleanup(cleanup)]) :-
    readings([], 0.08, 0.08, [0.4, 0.1, 0.3], Facts),
    memberchk(part_seen(cube1, _), Facts),
    \+ memberchk(part_seen(cube2, _), Facts).

:- end_tests(kb_sensing).
