:- begin_tests(kb_world).
:- use_module(world).

world(r_world, [ frame(park, xyz(0.3, 0, 0.4)),
                 frame(up, relative(park, xyz(0, 0, 0.1))),
                 frame(upper, relative(up, xyz(0, 0, 0.1))),
                 part(cube, 0.05),
                 feeder(pickup, cube, xyz(0.45, -0.2, 0.025), xyz(0.1, 0, 0), 3),
                 fixture(fix, xyz(0.45, 0.25, 0.01)) ]).

setup :- world(R, Ds), declare_world(R, Ds).
cleanup :- forget_world(r_world).

near(A, B) :- abs(A - B) < 1e-9.

test(relative_frames, [setup(setup), cleanup(cleanup), true(Z =:= 0.6)]) :-
    with_model(r_world, [], position(upper, xyz(_, _, Z0))),
    Z is round(Z0 * 1000) / 1000.
test(feeder_and_fixture_are_frames, [setup(setup), cleanup(cleanup), set(F == [fix, park, pickup, up, upper])]) :-
    with_model(r_world, [], frame(F)).
test(sum_of_places, [setup(setup), cleanup(cleanup)]) :-
    with_model(r_world, [], position(pickup + xyz(0.1, 0, 0), xyz(X, _, _))),
    near(X, 0.55).
test(dist, [setup(setup), cleanup(cleanup)]) :-
    with_model(r_world, [], dist(park, up, D)),
    near(D, 0.1).
test(value_names_a_setting, [setup(setup), cleanup(cleanup), true(V =:= 0.02)]) :-
    with_model(r_world, [], value(small_arm_error, V)).
test(value_arithmetic, [setup(setup), cleanup(cleanup)]) :-
    with_model(r_world, [], value(abs(0.03 - dist(park, up)) + 1, V)),
    near(V, 1.07).
test(unknown_setting_is_an_error, [setup(setup), cleanup(cleanup), throws(error(existence_error(setting, _), _))]) :-
    with_model(r_world, [], value(no_such_setting, _)).
test(feeder_slots, [setup(setup), cleanup(cleanup)]) :-
    with_model(r_world, [], ( feeder_slot(pickup + xyz(0.2, 0, 0)),
                              \+ feeder_slot(pickup + xyz(0.3, 0, 0)),
                              \+ feeder_slot(pickup + xyz(0.05, 0, 0)) )).
test(no_part_expected_where_a_grasp_missed, [setup(setup), cleanup(cleanup)]) :-
    with_model(r_world, [clear_hand], part_expected_at(pickup)),
    \+ with_model(r_world, [clear_hand, grasp_missed_at = pickup], part_expected_at(pickup)).
test(part_near_nearest_first, [setup(setup), cleanup(cleanup), true(P == xyz(0.49, -0.2, 0.025))]) :-
    Seen = [part_seen(a, xyz(0.49, -0.2, 0.025)), part_seen(b, xyz(0.52, -0.2, 0.025)),
            part_seen(c, xyz(0.7, -0.2, 0.025))],
    with_model(r_world, Seen, once(part_near(pickup, P))).
test(lift_point_keeps_a_high_arm, [setup(setup), cleanup(cleanup), true(Z =:= 0.4)]) :-
    with_model(r_world, [], lift_point(park, xyz(_, _, Z))).
test(lift_point_raises_a_low_arm, [setup(setup), cleanup(cleanup), true(Z =:= 0.12)]) :-
    with_model(r_world, [], lift_point(pickup, xyz(_, _, Z))).
test(runs_are_apart, [setup(setup), cleanup((cleanup, forget_world(r_other)))]) :-
    declare_world(r_other, [frame(park, xyz(9, 9, 9))]),
    with_model(r_world, [], position(park, xyz(X1, _, _))),
    with_model(r_other, [], position(park, xyz(X2, _, _))),
    near(X1, 0.3), near(X2, 9),
    \+ with_model(r_other, [], frame(pickup)).

:- end_tests(kb_world).
