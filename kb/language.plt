:- begin_tests(kb_language).
:- use_module(language).
:- use_module(world).

decls([0-robot([max_hand_opening = 0.08]), 1-frame(park, xyz(0.3, 0, 0.4)), 2-part(cube, 0.05),
       3-feeder(pickup, cube, xyz(0.45, -0.2, 0.025), xyz(0.1, 0, 0), 3),
       4-frame(up, relative(pickup, xyz(0, 0, 0.15)))]).

messages(Errors, Ms) :- findall(L-M, member(_{line: L, message: M, arg: _}, Errors), Ms0),
    findall(L-M, member(_{line: L, message: M}, Errors), Ms1), append(Ms0, Ms1, Ms2), sort(Ms2, Ms).

test(syntax_table, [true(Names == [close_hand, move, move_directly, open_hand])]) :-
    syntax_table(Rows),
    findall(N, member(_{name: N, arity: _, words: _}, Rows), Ns),
    msort(Ns, Names).
test(good_program, [true(Errors == [])]) :-
    decls(Ds),
    check_program(Ds, [5-move(up), 6-open_hand(0.08), 7-move_directly(pickup), 8-close_hand(0.05)], Errors).
test(undeclared_frame) :-
    decls(Ds),
    check_program(Ds, [5-move(nowhere)], [E]),
    E.line == 5, E.arg == 1,
    contains(E.message, "frame nowhere is not declared").
test(width_out_of_range) :-
    decls(Ds),
    check_program(Ds, [5-open_hand(0.2)], [E]),
    contains(E.message, "out of range").
test(unknown_instruction) :-
    check_program([0-robot([max_hand_opening = 0.08])], [1-fly(away)], [E]),
    contains(E.message, "fly/1 is not an instruction").
test(declarations_that_clash_or_refer_to_nothing, [true(Lines == [2, 3, 4, 5])]) :-
    check_program([0-robot([max_hand_opening = 0.08]),
                   1-frame(a, xyz(0, 0, 0)), 2-frame(a, xyz(1, 1, 1)),
                   3-frame(b, relative(c, xyz(0, 0, 0))),
                   4-feeder(f, nothing, xyz(0, 0, 0), xyz(0, 0, 0), 2),
                   5-part(huge, 0.5)],
                  [6-move(a)], Errors),
    findall(L, member(_{line: L, message: _}, Errors), Lines0), sort(Lines0, Lines).
test(relative_cycle) :-
    check_program([0-robot([max_hand_opening = 0.08]),
                   1-frame(a, relative(b, xyz(0, 0, 0))), 2-frame(b, relative(a, xyz(0, 0, 0)))],
                  [3-move(a)], Errors),
    Errors = [E|_],
    contains(E.message, "relative to itself").
test(normal_instruction, [cleanup(forget_world(r_lang)), true(N == move(xyz(0.55, -0.2, 0.025)))]) :-
    decls(Ds0), pairs_values(Ds0, Ds),
    declare_world(r_lang, Ds),
    normal_instruction(r_lang, move(pickup + xyz(0.1, 0, 0)), N).
test(normal_width, [true(N == open_hand(0.075))]) :-
    normal_instruction(r_lang, open_hand(0.05 + grasp_clearance), N).
test(instruction_text, [true(T == "MOVE ARM TO pickup DIRECTLY")]) :-
    instruction_text(move_directly(pickup), T).

contains(S, Sub) :- once(sub_string(S, _, _, _, Sub)).

:- end_tests(kb_language).
