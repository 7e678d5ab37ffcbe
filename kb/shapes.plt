:- begin_tests(kb_shapes).
:- use_module(shapes).
:- use_module(ops, [op(_, _, _)]).

refused(Kind, Clause, Part) :-
    catch(( clause_shape(Kind, Clause), Message = none ), error(E, _), shape_message(E, Message)),
    Message \== none,
    sub_string(Message, _, _, _, Part), !.

shape_message(domain_error(D, M), T) :- ( string(M) -> T = M ; format(string(T), "~w: ~q", [D, M]) ).

% What the parser relies on of an instruction's words.
test(an_instruction_is_written_in_words) :-
    refused(instruction, instruction(h2e, syntax([])), "has no words"),
    refused(instruction, instruction(h2s(F), syntax([frame(F)])), "starts with a keyword"),
    refused(instruction, instruction(h2t, syntax(['FRAME'])), "starts a declaration"),
    refused(instruction, instruction(h2u, words(['GO'])), "syntax([Word, ...])"),
    refused(instruction, instruction(h2v, syntax(['go'])), "capitals"),
    refused(instruction, instruction(h2w, syntax(['GO', 'A-B'])), "capitals"),
    refused(instruction, instruction(h2x(F), syntax(['GO', frame(_)])), "names none of its arguments"),
    refused(instruction, instruction(h2y(F, D), syntax(['GO', frame(F)])), "exactly one slot"),
    refused(instruction, instruction(h2z(F), syntax(['GO', frame(F), width(F)])), "exactly one slot"),
    refused(instruction, instruction(h3a(F), syntax(['GO', place(F)])), "neither a keyword nor a slot"),
    refused(instruction, instruction(h3b(x), syntax(['GO'])), "distinct variables"),
    refused(instruction, instruction(h3c(F, F), syntax(['GO', frame(F)])), "distinct variables"),
    refused(instruction, instruction(stop(F), syntax(['STOP', width(F)])), "a recovery action"),
    refused(instruction, instruction(_, syntax(['GO'])), "a variable"),
    refused(instruction, instruction(h3d, syntax(['A','B','C','D','E','F','G','H','I','J','K','L','M'])),
            "max_instruction_words"),
    clause_shape(instruction, instruction(go_to(F, D), syntax(['GO', 'TO', frame(F), 'AT', width(D)]))),
    clause_shape(instruction, instruction(home, syntax(['HOME']))).
test(a_fact_is_not_a_condition) :-
    refused(sensor_rule, sensor_rule(s, if [] then not x), "not a fact"),
    refused(sensor_rule, sensor_rule(s, if [] then (_ = 1)), "attribute"),
    refused(sensor_rule, sensor_rule(s, if [_] then x), "a condition is a variable"),
    refused(recovery_rule, recovery_rule(r, to_obtain [1 < 2] when [] do []), "not a fact"),
    refused(recovery_rule, recovery_rule(r, to_obtain [x] when [] do [resume(later)]), "retry, next or at(Label)"),
    refused(postcondition, post(p, [add(not x)]), "effects"),
    refused(postcondition, post(p, [add(3)]), "effects"),
    refused(precondition, prec(p, [_]), "a variable"),
    refused(sensed_attribute, sensed_attribute(f(x)), "an atom"),
    refused(watched_during, watched_during("arm"), "an atom"),
    clause_shape(recovery_rule, recovery_rule(r, to_obtain [_] when [] do [stop(why)])),
    clause_shape(recovery_rule, recovery_rule(r, to_obtain [not part_misplaced(P)] when [part_placed(P, _)] do [resume(at(here))])).
test(a_robot_command_is_written_in_its_head) :-
    refused(robot_command, robot_command(c, go), "a dict written in the head"),
    refused(robot_command, robot_command(c, _{op: fly}), "a dict written in the head"),
    refused(robot_command, robot_command(c, _{op: move, target: _}), "has the keys op, target, directly"),
    refused(robot_command, (robot_command(c, _) :- true), "a dict written in the head"),
    clause_shape(robot_command, (robot_command(c(F), _{op: move, target: [X, Y, Z], directly: @(false)}) :-
                                     kb_world:position(F, xyz(X, Y, Z)))).
test(what_a_run_is_told_is_checked,
     [ nondet,
       setup(( kb_world:declare_world(r_small, [robot([max_hand_opening = 0.08])]),
               kb_world:declare_world(r_wide, [robot([max_hand_opening = 0.09])]) )),
       cleanup(( kb_world:forget_world(r_small), kb_world:forget_world(r_wide) )) ]) :-
    command_shape(r_small, c, _{op: move, target: [0.5, 0, 0.2], directly: @(true)}),
    command_shape(r_small, c, _{op: hand, width: 0.05, grip: @(false)}),
    catch(command_shape(r_small, c, _{op: move, target: [a, 0, 0], directly: @(true)}), error(domain_error(robot_command, M1), _), true),
    sub_string(M1, _, _, _, "three numbers"),
    catch(command_shape(r_small, c, _{op: hand, width: 0.5, grip: @(false)}), error(domain_error(robot_command, _), _), Refused = true),
    Refused == true,
    % the run's robot decides how wide a hand opens
    catch(command_shape(r_small, c, _{op: hand, width: 0.085, grip: @(false)}), error(domain_error(robot_command, M3), _), true),
    sub_string(M3, _, _, _, "from 0 to 0.08 m"),
    command_shape(r_wide, c, _{op: hand, width: 0.085, grip: @(false)}),
    catch(steps_shape(g, [move(p), nothing(1)]), error(domain_error(compound_action, M2), _), true),
    sub_string(M2, _, _, _, "instruction or a compound action"),
    steps_shape(g, [move(p), open_hand(0.08)]).

:- end_tests(kb_shapes).
