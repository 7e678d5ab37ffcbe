:- begin_tests(kb_compound).
:- use_module(compound).
:- use_module(world, [declare_world/2, forget_world/1]).
:- use_module(rulebase, [add_rules_text/5, remove_rules/1]).
:- use_module(settings, [kb_setting/2]).
:- use_module(library(lists), [member/2]).

setup(Ids) :-
    declare_world(r_cmp, [frame(park, xyz(0.3, 0, 0.4))]),
    add_rules_text("compound_action(t_twice(F), [move(F), t_once(F)]).
                    compound_action(t_once(F), [move_directly(F)]).
                    compound_action(t_forever(F), [t_forever(F)]).
                    compound_action(t_nest(F, N), [t_nest(F, M)]) :- N > 1, M is N - 1.
                    compound_action(t_nest(F, 1), [move(F)]).", test, 0, Ids, none).
cleanup(Ids) :-
    forget_world(r_cmp),
    forall(member(Id, Ids), remove_rules(Id)).

test(parts_of_parts, [setup(setup(Ids)), cleanup(cleanup(Ids))]) :-
    primitive_parts(r_cmp, [], [t_twice(park), move(park)], Parts),
    Parts == [move(park), move_directly(park), move(park)].
% An instruction is reached fewer than max_compound_depth compound actions
% down: past that, the compound expands to nothing (and one inside itself ends).
test(nesting_is_bounded_by_max_compound_depth, [setup(setup(Ids)), cleanup(cleanup(Ids))]) :-
    kb_setting(max_compound_depth, Max),
    Within is Max - 1,
    primitive_parts(r_cmp, [], [t_nest(park, Within)], [move(park)]),
    \+ primitive_parts(r_cmp, [], [t_nest(park, Max)], _),
    \+ primitive_parts(r_cmp, [], [t_forever(park)], _).
test(instruction_kinds, [setup(setup(Ids)), cleanup(cleanup(Ids))]) :-
    instruction_kind(move(park), move),
    instruction_kind(close_hand(0.05), hand),
    instruction_kind(t_twice(park), compound).

:- end_tests(kb_compound).
