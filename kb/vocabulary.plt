:- begin_tests(kb_vocabulary).
:- use_module(vocabulary).
:- use_module(ops, [op(_, _, _)]).

test(words_become_their_implementations) :-
    compile_body((holds(arm = F), position(F, P), member(X, [P]), \+ X == a), B),
    B == (kb_world:holds(arm = F), kb_world:position(F, P), lists:member(X, [P]), \+ system:(X == a)).
test(not_is_negation) :-
    compile_body(not holds(clear_hand), B),
    B == (\+ kb_world:holds(clear_hand)).
test(meta_arguments_are_compiled_too) :-
    compile_body(findall(F, holds(F), Fs), B),
    B = findall(F1, kb_world:holds(F2), Fs1), F1 == F2, Fs1 == Fs,
    compile_body(aggregate_all(count, holds(_), _), _),
    compile_body(forall(holds(F3), atom(F3)), _).
test(outside_the_vocabulary, [throws(error(permission_error(call, vocabulary, shell(ls)), _))]) :-
    compile_body((true, shell(ls)), _).
test(no_module_qualification, [throws(error(permission_error(call, vocabulary, lists:member(_, _)), _))]) :-
    compile_body(lists:member(_, _), _).
test(no_variable_goals, [throws(error(instantiation_error, vocabulary(_)))]) :-
    compile_body(findall(x, _, _), _).
test(no_unknown_aggregates, [throws(error(permission_error(call, vocabulary, _), _))]) :-
    compile_body(aggregate_all(call(shell), true, _), _).
test(every_word_is_documented, [nondet]) :-
    forall(vocabulary(N, A, C, S), ( atom(N), integer(A), atom(C), string(S) )),
    vocabulary(holds, 1, model, _),
    vocabulary(findall, 3, control, _).
test(what_a_goal_reads) :-
    compile_body((holds(object_held), \+ holds(clear_hand), part_expected_at(x)), B),
    goal_reads(B, Reads),
    memberchk(pos(object_held), Reads),
    memberchk(neg(clear_hand), Reads),
    memberchk(neg(object_held), Reads).
test(the_rule_stack_follows_backtracking) :-
    forget_rules,
    enter_rule(r1, O1),
    (   enter_rule(r2, O2), rule_stack([r2, r1, r2]), leave_rule(O2), fail
    ;   rule_stack([r1, r2])                    % r2 is the one entered last
    ),
    leave_rule(O1),
    rule_stack([r2]).
test(bounded_words, [throws(error(resource_error(_), _))]) :-
    kb_vocabulary:bounded_numlist(1, 100000000, _).
test(bounded_text, [throws(error(resource_error(_), _))]) :-
    length(L, 70000), maplist(=(0'a), L),
    kb_vocabulary:bounded_text(atom_codes, [_, L]).
test(bounded_text_from_a_string, [throws(error(resource_error(max_text_length), _))]) :-
    length(L, 70000), maplist(=(0'a), L), string_codes(S, L),
    kb_vocabulary:bounded_text(sub_atom, [S, _, _, _, _]).

test(sorting_long_shared_texts_is_refused, [throws(error(resource_error(max_sort_size), _))]) :-
    length(Cs, 4000), maplist(=(0'a), Cs), string_codes(S, Cs),
    length(L, 20000), maplist(=(S), L),
    kb_vocabulary:bounded_msort(L, _).
test(sorting_small_terms_is_fine) :-
    numlist(1, 50000, L), reverse(L, R),
    kb_vocabulary:bounded_msort(R, S), S == L.
test(memberchk_goes_step_by_step) :-
    kb_vocabulary:stepwise_memberchk(b, [a, b, c]),
    \+ kb_vocabulary:stepwise_memberchk(d, [a, b, c]),
    kb_vocabulary:stepwise_subtract([a, b, c, b], [b], R), R == [a, c].
test(text_made_in_a_call_is_bounded, [throws(error(resource_error(max_text_per_call), _))]) :-
    forget_rules,
    length(Cs, 4000), maplist(=(0'a), Cs), atom_codes(A, Cs),
    findall(S, kb_vocabulary:bounded_text(sub_atom, [A, _, _, _, S]), _).

test(a_list_too_long_to_count_is_too_long, [throws(error(resource_error(max_text_length), _))]) :-
    length(L, 2000000), maplist(=(0'1), L),
    kb_vocabulary:bounded_text(number_codes, [_, L]).
test(a_separator_counts_each_time_it_joins, [throws(error(resource_error(max_text_length), _))]) :-
    length(Cs, 100), maplist(=(0'a), Cs), atom_codes(Sep, Cs),
    length(L, 100), maplist(=(''), L),
    kb_vocabulary:bounded_text(atomic_list_concat, [L, Sep, _]).
test(a_soft_cut_condition_is_read_under_negation) :-
    compile_body((holds(fact_b) *-> fail ; true), B),
    goal_reads(B, Reads),
    memberchk(neg(fact_b), Reads).

:- end_tests(kb_vocabulary).
