:- begin_tests(kb_analysis).
:- use_module(reprise, [init_kb/0]).
:- use_module(analysis).
:- use_module(world, [world_declaration/2]).

decls([_{line: 0, kind: "robot", name: "a_robot", quantities: _{max_hand_opening: 0.08}},
       _{line: 1, kind: "frame", name: "park", at: [0.3, 0.0, 0.4]},
       _{line: 2, kind: "part", name: "cube", size: 0.05},
       _{line: 3, kind: "feeder", name: "pickup", part: "cube", at: [0.45, -0.2, 0.025],
         pitch: [0.1, 0, 0], count: 3},
       _{line: 4, kind: "frame", name: "up", relative_to: "pickup", offset: [0, 0, 0.15]}]).
instrs([_{line: 5, name: "move_directly", args: ["pickup"]},
        _{line: 6, name: "close_hand", args: [0.05]},
        _{line: 7, name: "move", args: ["park"]}]).

test(check_reports_kinds) :-
    init_kb, decls(D), instrs(I), check(D, I, C),
    C.errors == [],
    C.kinds == [move, hand, move].
test(coverage_names_the_gaps) :-
    init_kb, decls(D), instrs(I),
    coverage(D, I, [[], [], []], [_, Close, _]),
    memberchk("object_size = 0.05", Close.unrecoverable),
    \+ memberchk("object_held", Close.unrecoverable).
% A fault's goals are at risk only where what it needs is expected: a slip
% threatens the part held after the grasp, not before it; each at risk names
% the rules that could obtain it again, none for a gap.
test(coverage_follows_what_is_expected) :-
    init_kb, decls(D), instrs(I),
    Slip = _{fault: "slip", threatens: [_{goal: "object_held", when: "object_held"}]},
    Stuck = _{fault: "stuck", threatens: [_{goal: "clear_hand", when: "true"}]},
    coverage(D, I, [[Slip], [], [Slip, Stuck]], [Before, _, After]),
    Before.faults = [_{fault: slip, threatens: []}],
    After.faults = [_{fault: slip, threatens: [T]}, _{fault: stuck, threatens: [G]}],
    T.fact == "object_held", memberchk(regrasp_next, T.rules),
    G = _{fact: "clear_hand", rules: []},
    After.gaps == ["clear_hand"].
test(places_of_frames_and_feeder_slots) :-
    init_kb, decls(D),
    places(D, Places),
    memberchk(_{kind: frame, name: park, line: 1, at: [0.3, 0.0, 0.4]}, Places),
    findall(K-P, member(_{kind: feeder_slot, name: pickup, slot: K, size: 0.05, part: P, line: 3, at: _},
                        Places), Slots),
    Slots == [1-cube1, 2-cube2, 3-cube3].
% The parts of one PART are numbered across the feeders, in the order they are
% declared; a name that would stand for two things is refused where it is.
test(parts_are_named_across_the_feeders) :-
    init_kb,
    D = [_{line: 0, kind: "robot", name: "a_robot", quantities: _{max_hand_opening: 0.08}},
         _{kind: part, name: cube, line: 1, size: 0.05},
         _{kind: feeder, name: f1, line: 2, part: cube, at: [0.5, -0.2, 0.025], pitch: [0.1, 0, 0], count: 2},
         _{kind: feeder, name: f2, line: 3, part: cube, at: [0.5, 0.2, 0.025], pitch: [0.1, 0, 0], count: 2}],
    places(D, Places),
    findall(F-K-P, member(_{kind: feeder_slot, name: F, slot: K, part: P, size: _, line: _, at: _}, Places), Slots),
    Slots == [f1-1-cube1, f1-2-cube2, f2-1-cube3, f2-2-cube4],
    check([_{kind: frame, name: cube4, line: 4, at: [0.3, 0, 0.4]}, _{kind: part, name: cube7, line: 5, size: 0.04},
           _{kind: frame, name: cube01, line: 6, at: [0.3, 0, 0.4]}, _{kind: frame, name: cube5, line: 7, at: [0.3, 0, 0.4]}|D],
          [], R),
    findall(L-N, member(_{line: L, name: N, message: _}, R.errors), Clashes),
    Clashes == [4-cube4, 5-cube7].   % cube01 is no part's name, nor cube5 (four parts)
% Each works in a world of its own, forgotten when it is done (or fails).
test(scratch_worlds_are_forgotten) :-
    init_kb, decls(D), instrs(I),
    coverage(D, I, [[], [], []], _),
    part_kinds(D, I, Kinds),
    Kinds == [[], [], []],
    places(D, _),
    catch(coverage(D, I, [[not_a_strike], [], []], _), error(_, _), true),  % an error inside
    thread_self(Me),
    forall(member(Kind, [coverage, parts, places]),
           ( format(atom(Run), "~w-~w", [Kind, Me]), \+ world_declaration(Run, _) )).

:- end_tests(kb_analysis).
