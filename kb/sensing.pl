:- module(kb_sensing,
          [ readings_terms/2,       % +Readings:dict, -Terms:list
            interpret/3             % +Run, +Readings:list, -Facts:list
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(lists), [member/2, append/3]).
:- use_module(library(apply), [foldl/4]).
:- use_module(world, [with_model/3]).
:- use_module(models, [conditions/1]).
:- use_module(rules, []).

/** <module> From raw sensor readings to model facts

The robot's raw readings arrive as a dict (from Python); readings_terms/2
turns them into terms, and interpret/3 applies the sensor rules
`if D.. then C` of kb_rules, in order, each seeing the readings and what
earlier rules concluded. The conclusions are the sensed part of
CurrentModel.

    ?- readings_terms(_{touching: ["left", "right"], gripper_width: 0.05,
                        gripper_target: 0.04, arm_position: [0.5, 0, 0.1],
                        parts: []}, Rs).
    Rs = [finger_touch(left), finger_touch(right), gripper_width(0.05),
          gripper_target(0.04), arm_position(xyz(0.5, 0, 0.1))].

Any sensor can be added by giving its readings a term here and its
interpretation as sensor rules.
*/

%!  readings_terms(+Readings:dict, -Terms:list) is det.
%
%   Readings has `touching` (finger names), `gripper_width`,
%   `gripper_target`, `arm_position` ([X,Y,Z]) and `parts` (a list of
%   [Name, X, Y, Z, TiltDegrees] from the part sensor).
readings_terms(R, Terms) :-
    findall(finger_touch(F), ( member(S, R.touching), atom_string(F, S) ), Touch),
    [X, Y, Z] = R.arm_position,
    findall(part_pose(P, xyz(PX, PY, PZ), Tilt),
            ( member([N, PX, PY, PZ, Tilt], R.parts), atom_string(P, N) ),
            Parts),
    append([Touch,
            [gripper_width(R.gripper_width), gripper_target(R.gripper_target),
             arm_position(xyz(X, Y, Z))],
            Parts], Terms).

%!  interpret(+Run, +Readings:list, -Facts:list) is det.
%
%   Facts are the conclusions of the sensor rules over Readings, in the
%   order the rules gave them, without duplicates.
interpret(Run, Readings, Facts) :-
    findall(Name-Rule, kb_rules:sensor_rule(Name, Rule, _), Rules),
    foldl(apply_sensor_rule(Run, Readings), Rules, [], Facts).

apply_sensor_rule(Run, Readings, _Name-(if Data then Conclusion), Facts0, Facts) :-
    append(Readings, Facts0, Known),
    findall(Conclusion, with_model(Run, Known, conditions(Data)), Cs),
    foldl(add_new, Cs, Facts0, Facts).

add_new(F, Fs0, Fs) :-
    (   memberchk(F, Fs0) -> Fs = Fs0 ; append(Fs0, [F], Fs) ).
