:- module(kb_world,
          [ declare_world/2,        % +Run, +Declarations:list
            forget_world/1,         % +Run
            world_declaration/2,    % ?Run, ?Declaration
            with_model/3,           % +Run, +Facts:list, :Goal
            holds/1,                % ?Fact
            current_run/1,          % -Run
            frame/1,                % ?Frame
            declared_frame/2,       % +Run, ?Frame
            position/2,             % +Place, -Position:xyz(X,Y,Z)
            normal_place/2,         % +Place, -Place
            round4/2,               % +Number, -Rounded
            dist/3,                 % +Place1, +Place2, -Distance
            value/2,                % +Expression, -Number
            robot_quantity/2,       % ?Name, -Meaning:string
            robot_value/3,          % +Run, +Name, -Number
            declared_robot/2,       % +Decls:list(pair), -Quantities:list
            feeder_pitch/1,         % -Pitch:xyz(DX,DY,DZ)
            feeder_slot/1,          % +Place
            feeder_part_size/1,     % -Size
            part_size/2,            % +Part, -Size
            part_name/3,            % +Part, ?N, ?Name
            slot_position/3,        % +Feeder, ?K, -Position
            part_expected_at/1,     % +Place
            part_near/2,            % +Place, -Position
            part_seen_at/1,         % +Place
            approach_point/2,       % +Place, -Above:xyz
            lift_point/2            % +Place, -Up:xyz
          ]).
:- use_module(library(lists), [member/2]).
:- use_module(library(apply), [maplist/3]).
:- use_module(library(error), [must_be/2]).
:- use_module(settings, [kb_setting/2]).

:- meta_predicate with_model(+, +, 0).

:- dynamic world_declaration/2,
           world_frame/3.            % Run, Frame, xyz(X, Y, Z): where each frame is, worked out once

/** <module> The world a run's program declares, and reasoning about places

A program declares frames, parts and feeders; declare_world/2 records them
for one run, so that runs never see each other's world. Everything the
rules ask about places (where a frame is, how far apart two places are,
where the next part in the feeder lies) is answered here.

Rules are always evaluated *in a model*: with_model/3 names the run and the
list of facts the rule may look at, and holds/1 reads that list. The model
is kept in a per-thread global variable, so concurrent runs (one Prolog
engine per Python thread in janus) cannot disturb each other.

    ?- declare_world(r1, [frame(park, xyz(0.3,0,0.5)),
                          frame(up, relative(park, xyz(0,0,0.1)))]),
       with_model(r1, [arm = park], (holds(arm = F), position(up, P))).
    F = park, P = xyz(0.3, 0, 0.6).

Places are frame names, xyz(X,Y,Z) positions, or sums `Place + xyz(..)`
(the paper's `NextPickUp = X + d`).

The robot that does the work is part of a run's world too: the knowledge
names no robot, and what its rules need of one (robot_quantity/2: its
largest opening) the robot's description declares as a run starts
(`robot([max_hand_opening = 0.08])`, sim/robot.py), as it declares the
cell's places.
*/

%!  robot_quantity(?Name, -Meaning:string) is nondet.
%
%   Name is something the rules need to know of the robot, a value/2 name
%   like a setting's, that each run's robot declares.
robot_quantity(max_hand_opening, "the widest the gripper opens (m)").

%!  robot_value(+Run, +Name, -Value) is det.
%
%   Value is Name (robot_quantity/2) of the robot Run's world declares.
%   Throws when it declares none: a number the rules depend on is never
%   made up.
robot_value(Run, Name, Value) :-
    (   world_declaration(Run, robot(Quantities)),
        memberchk(Name = Value0, Quantities)
    ->  Value = Value0
    ;   throw(error(existence_error(robot_quantity, Name), context(Run, _)))
    ).

%!  declared_robot(+Decls:list(pair), -Quantities:list) is det.
%
%   The robot Decls (Line-Declaration pairs, as a program is checked)
%   declare; throws when none.
declared_robot(Decls, Quantities) :-
    (   memberchk(_-robot(Quantities0), Decls)
    ->  Quantities = Quantities0
    ;   throw(error(existence_error(robot_declaration, program), _))
    ).

%!  declare_world(+Run, +Declarations:list) is det.
%
%   Records Declarations as Run's world, replacing any it had. Each is
%   frame(Name, xyz(X,Y,Z)), frame(Name, relative(Base, xyz(DX,DY,DZ))),
%   part(Name, Size), feeder(Name, Part, xyz(X,Y,Z), xyz(DX,DY,DZ),
%   Count) or fixture(Name, xyz(X,Y,Z)); a feeder also defines the frame
%   Name at its first slot, a fixture the frame Name at its top centre.
declare_world(Run, Declarations) :-
    must_be(atom, Run),
    must_be(list, Declarations),
    forget_world(Run),
    forall(member(D, Declarations), assertz(world_declaration(Run, D))),
    forall(( declared_frame(Run, F), frame_position(Run, F, P, [F]) ),
           assertz(world_frame(Run, F, P))).

%!  forget_world(+Run) is det.
forget_world(Run) :-
    retractall(world_declaration(Run, _)),
    retractall(world_frame(Run, _, _)).

declared_frame(Run, Frame) :-
    (   world_declaration(Run, frame(Frame, _))
    ;   world_declaration(Run, feeder(Frame, _, _, _, _))
    ;   world_declaration(Run, fixture(Frame, _))
    ).

%!  with_model(+Run, +Facts:list, :Goal) is nondet.
%
%   Calls Goal with holds/1 reading Facts and the world of Run.
with_model(Run, Facts, Goal) :-
    b_setval(reprise_model, model(Run, Facts)),
    call(Goal).

%!  holds(?Fact) is nondet.
%
%   Fact is in the model being reasoned about (see with_model/3).
holds(Fact) :-
    b_getval(reprise_model, model(_, Facts)),
    member(Fact, Facts).

%!  current_run(-Run) is det.
current_run(Run) :-
    b_getval(reprise_model, model(Run, _)).

%!  frame(?Frame) is nondet.
%
%   Frame is declared in the current run (a feeder is a frame too).
frame(Frame) :-
    current_run(Run),
    declared_frame(Run, Frame).

%!  position(+Place, -Position) is semidet.
%
%   Position is xyz(X,Y,Z) of Place in the current run.
position(Place, _) :-
    var(Place), !,
    fail.
position(xyz(X, Y, Z), xyz(X, Y, Z)) :- !.
position(A + B, xyz(X, Y, Z)) :- !,
    position(A, xyz(X1, Y1, Z1)),
    position(B, xyz(X2, Y2, Z2)),
    X is X1 + X2, Y is Y1 + Y2, Z is Z1 + Z2.
position(A - B, xyz(X, Y, Z)) :- !,
    position(A, xyz(X1, Y1, Z1)),
    position(B, xyz(X2, Y2, Z2)),
    X is X1 - X2, Y is Y1 - Y2, Z is Z1 - Z2.
position(Frame, Position) :-
    atom(Frame),
    current_run(Run),
    once(world_frame(Run, Frame, P)),
    Position = P.

frame_position(Run, Frame, Position, Seen) :-
    (   world_declaration(Run, frame(Frame, Spec))
    ->  frame_spec_position(Spec, Run, Position, Seen)
    ;   world_declaration(Run, feeder(Frame, _, Position, _, _))
    ->  true
    ;   world_declaration(Run, fixture(Frame, Position))
    ).

frame_spec_position(xyz(X, Y, Z), _, xyz(X, Y, Z), _).
frame_spec_position(relative(Base, xyz(DX, DY, DZ)), Run, xyz(X, Y, Z), Seen) :-
    \+ memberchk(Base, Seen),
    frame_position(Run, Base, xyz(X0, Y0, Z0), [Base|Seen]),
    X is X0 + DX, Y is Y0 + DY, Z is Z0 + DZ.

%!  normal_place(+Place, -Normal) is semidet.
%
%   A declared frame name stays a name; any other place becomes its
%   xyz(X,Y,Z), rounded to 0.1 mm so that models print readably.
normal_place(Place, Place) :-
    atom(Place), frame(Place), !.
normal_place(Place, xyz(X, Y, Z)) :-
    position(Place, xyz(X0, Y0, Z0)),
    maplist(round4, [X0, Y0, Z0], [X, Y, Z]).

%!  round4(+Number, -Rounded) is det.
%
%   Number rounded to 0.1 mm (four places), as models print places and widths.
round4(V, R) :- R is round(V * 10000) / 10000.

%!  dist(+Place1, +Place2, -Distance) is semidet.
dist(P1, P2, D) :-
    position(P1, xyz(X1, Y1, Z1)),
    position(P2, xyz(X2, Y2, Z2)),
    D is sqrt((X1-X2)**2 + (Y1-Y2)**2 + (Z1-Z2)**2).

%!  value(+Expression, -Number) is semidet.
%
%   Evaluates what rules compare: numbers, names of settings (see
%   kb_settings) and of the robot's quantities (robot_quantity/2, of the
%   current run's robot), `dist(Place1, Place2)`, `abs(E)`, `round(E)`,
%   `min`/`max` and the arithmetic operators over those.
value(E, _) :-
    var(E), !,
    fail.
value(N, N) :-
    number(N), !.
value(dist(A, B), D) :- !,
    dist(A, B, D).
value(Name, V) :-
    atom(Name), robot_quantity(Name, _), !,
    current_run(Run),
    robot_value(Run, Name, V).
value(Name, V) :-
    atom(Name), !,
    kb_setting(Name, V).
value(abs(E), V) :- !, value(E, V0), V is abs(V0).
value(round(E), V) :- !, value(E, V0), V is round(V0).
value(min(A, B), V) :- !, value(A, VA), value(B, VB), V is min(VA, VB).
value(max(A, B), V) :- !, value(A, VA), value(B, VB), V is max(VA, VB).
value(E, V) :-
    compound(E),
    E =.. [Op, A, B],
    memberchk(Op, [+, -, *, /]), !,
    value(A, VA), value(B, VB),
    F =.. [Op, VA, VB],
    V is F.

%!  feeder_pitch(-Pitch) is nondet.
%
%   The step from one part in a feeder to the next (the paper's d), of
%   each feeder in turn.
feeder_pitch(Pitch) :-
    current_run(Run),
    world_declaration(Run, feeder(_, _, _, Pitch, _)).

%!  feeder_slot(+Place) is semidet.
%
%   Place is (within feeder_slot_tolerance of) one of the feeder's slots.
feeder_slot(Place) :-
    feeder_slot(Place, _).

feeder_slot(Place, Part) :-
    current_run(Run),
    world_declaration(Run, Feeder),
    Feeder = feeder(_, Part, _, _, _),
    kb_setting(feeder_slot_tolerance, Tol),
    position(Place, P),
    slot_position(Feeder, _, Slot),
    dist(P, Slot, D),
    D =< Tol, !.

%!  slot_position(+Feeder, ?K, -Position) is nondet.
%
%   Position is where slot K (from 1) of the FEEDER declaration Feeder is:
%   its first slot's position, moved K - 1 pitches. The one place slots are
%   placed (feeder_slot/2 here, places/2 for the cell and the simulator).
slot_position(feeder(_, _, xyz(X0, Y0, Z0), xyz(DX, DY, DZ), Count), K, xyz(X, Y, Z)) :-
    between(1, Count, K),
    X is X0 + (K - 1) * DX, Y is Y0 + (K - 1) * DY, Z is Z0 + (K - 1) * DZ.

%!  feeder_part_size(-Size) is semidet.
%
%   The declared size of the parts the feeder holds.
feeder_part_size(Size) :-
    current_run(Run),
    world_declaration(Run, feeder(_, Part, _, _, _)),
    world_declaration(Run, part(Part, Size)), !.

%!  part_size(+Part, -Size) is semidet.
%
%   The declared size of Part, one of the parts a PART declaration names
%   (they are named after it and numbered from 1: cube1, cube2, ...).
part_size(Part, Size) :-
    atom(Part),
    current_run(Run),
    world_declaration(Run, part(Name, Size)),
    part_name(Name, N, Part), N >= 1, !.

%!  part_name(+Part, ?N, ?Name) is semidet.
%
%   Name is the N-th part of PART Part that the feeders hold (numbered from
%   1 across the feeders, in the order they are declared): Part followed by
%   N (cube1, cube2, ...). The one place that names parts: the simulator
%   builds them so (places/2 says each feeder slot's), the camera's
%   readings name them so. With Name given: whether it is Part followed by
%   the digits of a whole number from 1 (no leading zero), and that number.
part_name(Part, N, Name) :-
    (   var(Name)
    ->  format(atom(Name), "~w~d", [Part, N])
    ;   atom(Name),
        atom_concat(Part, Digits, Name),
        atom_codes(Digits, [D|Ds]),
        D \== 0'0,                              % cube1, never cube01
        forall(member(C, [D|Ds]), code_type(C, digit)),
        number_codes(N, [D|Ds])
    ).

%!  part_expected_at(+Place) is semidet.
%
%   Knowing that: a part lies at every feeder slot the hand has not
%   already found empty or taken a part from.
part_expected_at(Place) :-
    feeder_slot(Place),
    \+ ( holds(grasp_missed_at = Missed), dist(Missed, Place, D1),
         kb_setting(feeder_slot_tolerance, T1), D1 =< T1 ),
    \+ ( holds(object_held) ).

%!  part_near(+Place, -Position) is nondet.
%
%   The part sensor sees a part, standing upright on the table, within
%   part_search_radius of Place (horizontally); nearest first.
part_near(Place, Position) :-
    position(Place, xyz(X, Y, _)),
    kb_setting(part_search_radius, R),
    findall(D-xyz(PX, PY, PZ),
            ( holds(part_seen(_, xyz(PX, PY, PZ))),
              D is sqrt((PX-X)**2 + (PY-Y)**2), D =< R ),
            Found),
    msort(Found, Sorted),
    member(_-Position, Sorted).

%!  part_seen_at(+Place) is semidet.
%
%   The part sensor sees a part within feeder_slot_tolerance of Place.
part_seen_at(Place) :-
    kb_setting(feeder_slot_tolerance, Tol),
    holds(part_seen(_, P)),
    dist(Place, P, D),
    D =< Tol, !.

%!  approach_point(+Place, -Above) is semidet.
%
%   The point approach_height above Place.
approach_point(Place, Above) :-
    kb_setting(approach_height, H),
    normal_place(Place + xyz(0, 0, H), Above).

%!  lift_point(+Place, -Up) is semidet.
%
%   Place raised, if need be, to safe_height: from there the hand can move
%   anywhere without sweeping parts off the table.
lift_point(Place, xyz(X, Y, Z)) :-
    position(Place, xyz(X, Y, Z0)),
    kb_setting(safe_height, H),
    Z is max(Z0, H).
