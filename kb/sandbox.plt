:- begin_tests(kb_sandbox).
:- use_module(sandbox).
:- use_module(rulebase).
:- use_module(world).
:- use_module(models).

refused(Text) :-
    add_rules_text(Text, test, 0, Ids, Error),
    Ids == [], Error = error(unsafe, _).

test(safe_body_is_accepted, [cleanup(remove_rules(Id))]) :-
    add_rules_text("knowing_that(test_arm(P)) :- holds(arm = P), position(P, _).", test, 0, [Id], none).
test(the_stored_body_calls_only_the_vocabulary, [cleanup(remove_rules(Id))]) :-
    add_rules_text("knowing_that(test_len(N)) :- findall(F, holds(F), Fs), length(Fs, N).", test, 0, [Id], none),
    clause(kb_rules:knowing_that(test_len(_)), Body),
    Body = (kb_vocabulary:enter_user_rule(Id, _),
            ( findall(_, kb_world:holds(_), _), kb_vocabulary:bounded_length(_, _),
              kb_vocabulary:leave_user_rule(_)
            ; kb_vocabulary:failed_user_rule(_) )).
test(every_word_passes_the_second_wall) :-
    forall(kb_vocabulary:vocabulary(Name, Arity, Category, _),
           (   Category == control
           ->  true
           ;   functor(G, Name, Arity),
               checked_body(G, _)
           )).
test(io_processes_network_threads_halt_are_refused) :-
    forall(member(T, ["knowing_that(a) :- shell('rm -rf /').",
                      "knowing_that(a) :- open('/etc/passwd', read, _).",
                      "knowing_that(a) :- read_term(user_input, _, []).",
                      "knowing_that(a) :- tcp_connect(localhost:80, _, []).",
                      "knowing_that(a) :- thread_create(true, _, []).",
                      "knowing_that(a) :- halt.",
                      "knowing_that(a) :- format('~w', [x]).",
                      "knowing_that(a) :- G = halt, call(G).",
                      "knowing_that(a) :- system:halt."]),
           refused(T)).
test(database_and_global_state_are_refused) :-
    forall(member(T, ["knowing_that(a) :- assertz(knowing_that(b)).",
                      "knowing_that(a) :- retract(recovery_rule(_, _, _)).",
                      "knowing_that(a) :- findall(x, retract(knowing_that(_)), _).",
                      "knowing_that(a) :- kb_world:forget_world(r1).",
                      "knowing_that(a) :- nb_setval(k, 1).",
                      "knowing_that(a) :- b_setval(reprise_model, model(r, [])).",
                      "knowing_that(a) :- set_prolog_flag(stack_limit, 1).",
                      "knowing_that(a) :- op(700, xfx, ===>).",
                      "knowing_that(a) :- tabled_call(between(1, 9, _)).",
                      "knowing_that(a) :- clause(knowing_that(_), _)."]),
           refused(T)).
test(coroutining_catching_sleeping_and_reading_are_refused) :-
    forall(member(T, ["knowing_that(a) :- put_attr(X, freeze, true), X = 1.",
                      "knowing_that(a) :- freeze(X, true), X = 1.",
                      "knowing_that(a) :- when(ground(X), true), X = 1.",
                      "knowing_that(a) :- dif(X, 1), X = 2.",
                      "knowing_that(a) :- catch(true, _, true).",
                      "knowing_that(a) :- setup_call_cleanup(true, true, true).",
                      "knowing_that(a) :- call_cleanup(true, true).",
                      "knowing_that(a) :- sleep(1).",
                      "knowing_that(a) :- term_to_atom(_, 'x').",
                      "knowing_that(a) :- forall(member(G, [true]), G)."]),
           refused(T)).
test(a_quasi_quotation_is_not_read, [true(Kind == invalid)]) :-
    add_rules_text("knowing_that(a) :- X = {|html||<b>x</b>|}.", test, 0, [], error(Kind, _)).
test(looping_rule_is_cut_off_naming_it,
     [cleanup(remove_rules(Id)), throws(error(resource_error(_), cut_off(_, [Id|_])))]) :-
    add_rules_text("knowing_that(test_loop) :- repeat, fail.", test, 0, [Id], none),
    limited(kb_rules:knowing_that(test_loop)).
test(deep_recursion_is_cut_off, [cleanup(remove_rules(Id)), throws(error(resource_error(_), _))]) :-
    add_rules_text("knowing_that(test_deep(N)) :- M is N + 1, knowing_that(test_deep(M)).", test, 0, [Id], none),
    limited(kb_rules:knowing_that(test_deep(0))).
test(time_limit_names_the_inner_rule, [cleanup(maplist(remove_rules, Ids))]) :-
    add_rules_text("knowing_that(test_outer) :- knowing_that(test_inner).
                    knowing_that(test_inner) :- between(1, inf, _), fail.", test, 0, Ids, none),
    Ids = [_, Inner],
    kb_settings:kb_setting(max_seconds_per_call, S),
    get_time(T0),
    catch(limited(kb_rules:knowing_that(test_outer)), error(resource_error(R), cut_off(_, Rules)), true),
    get_time(T1),
    memberchk(R, [time, inferences]),
    Rules = [Inner|_],
    T1 - T0 < S + 0.5.
test(a_rule_that_keeps_failing_fast_is_still_named, [cleanup(remove_rules(Id))]) :-
    % between its calls no rule is running: the one entered last is named
    add_rules_text("knowing_that(test_nope) :- fail.", test, 0, [Id], none),
    catch(limited((repeat, \+ kb_rules:knowing_that(test_nope), fail)),
          error(resource_error(_), cut_off(_, Rules)), true),
    memberchk(Id, Rules).
test(a_stack_overflow_names_the_rule, [cleanup(remove_rules(Id))]) :-
    add_rules_text("knowing_that(test_grow(L)) :- knowing_that(test_grow([x|L])).", test, 0, [Id], none),
    catch(limited(kb_rules:knowing_that(test_grow([]))), error(resource_error(R), cut_off(_, Rules)), true),
    memberchk(R, [stack, inferences]),
    memberchk(Id, Rules).
test(a_stack_overflow_names_the_rule_running_not_one_that_returned,
     [cleanup(maplist(remove_rules, [V, A]))]) :-
    add_rules_text("knowing_that(test_victim(1)) :- true.", test, 0, [V], none),
    add_rules_text("knowing_that(test_boom(X)) :- numlist(1, 100000, L), knowing_that(test_victim(_)), findall(L, between(1, inf, _), X).",
                   test, 0, [A], none),
    catch(limited(kb_rules:knowing_that(test_boom(_))), error(resource_error(stack), cut_off(_, Rules)), true),
    Rules = [A|_].
test(an_error_a_rule_raises_names_the_rule, [cleanup(maplist(remove_rules, Ids))]) :-
    add_rules_text("knowing_that(test_outer_err) :- knowing_that(test_bad_sum(_)).
                    knowing_that(test_bad_sum(X)) :- X is foo + 1.", test, 0, Ids, none),
    Ids = [_, Bad],
    catch(limited(kb_rules:knowing_that(test_outer_err)), E, true),
    E = error(type_error(evaluable, foo/0), in_rules([Bad|_], _)),
    error_text(E, Text),
    once(sub_string(Text, _, _, _, "foo/0")),
    once(sub_string(Text, _, _, _, "(in rule test (knowing_that test_bad_sum/1))")).
test(an_error_after_the_rule_returned_names_no_rule, [cleanup(remove_rules(Id))]) :-
    % the rule ran and ended; the error is the caller's own
    add_rules_text("knowing_that(test_fine(1)) :- true.", test, 0, [Id], none),
    catch(limited((kb_rules:knowing_that(test_fine(_)), atom_length(_, _))), E, true),
    E = error(instantiation_error, Context),
    Context \= in_rules(_, _).
test(big_integers_are_refused, [throws(error(resource_error(_), _))]) :-
    limited(_ is 7 ** 100000).
test(building_a_long_list_in_one_step_is_refused, [throws(error(resource_error(_), _))]) :-
    limited(kb_vocabulary:bounded_length(_, 50000000)).
test(query_reads_the_models, [setup(setup_run), cleanup(cleanup_run)]) :-
    run_query(r_sandbox, "holds(arm = A), in_model(expected, hand_opening = W)", 10, R),
    R.answers = [Answer],
    Answer.'A' == "park", Answer.'W' == "0.08",
    R.truncated == @(false).
test(query_answers_are_bounded_in_count, [setup(setup_run), cleanup(cleanup_run)]) :-
    run_query(r_sandbox, "between(1, 100, N)", 5, R),
    length(R.answers, 5),
    R.truncated == @(true).
test(query_answers_are_bounded_in_bytes, [setup(setup_run), cleanup(cleanup_run)]) :-
    run_query(r_sandbox, "between(1, 50, _), numlist(1, 1000, L), atomic_list_concat(L, A)", 50, R),
    R.truncated == @(true),
    length(R.answers, N), N < 50.
test(query_must_be_in_the_vocabulary, [setup(setup_run), cleanup(cleanup_run),
                                       throws(error(permission_error(call, vocabulary, shell(ls)), _))]) :-
    run_query(r_sandbox, "shell(ls)", 5, _).
test(query_cannot_read_the_internals, [setup(setup_run), cleanup(cleanup_run)]) :-
    forall(member(Q, ["model(R, current, F)", "kb_world:world_declaration(R, D)",
                      "clause(knowing_that(X), B)", "current_prolog_flag(F, V)",
                      "statistics(S, V)", "kb_models:model_fact(R, W, F)"]),
           catch(( run_query(r_sandbox, Q, 5, _), fail ),
                 error(permission_error(call, vocabulary, _), _), true)).
test(query_sees_its_own_run_only, [setup((setup_run, other_run)), cleanup((cleanup_run, forget_models(r_other)))]) :-
    run_query(r_sandbox, "in_model(current, F)", 50, R),
    forall(member(A, R.answers), A.'F' \== "secret_fact").

setup_run :-
    declare_world(r_sandbox, [frame(park, xyz(0.3, 0, 0.4))]),
    set_model(r_sandbox, current, [arm = park, clear_hand]),
    set_model(r_sandbox, expected, [arm = park, hand_opening = 0.08]).
cleanup_run :-
    forget_world(r_sandbox), forget_models(r_sandbox).
other_run :-
    set_model(r_other, current, [secret_fact]).

% A look at the sensors has a budget of its own, far below a call's.
test(a_look_past_its_budget_is_cut_off_naming_the_rule,
     [cleanup(remove_rules(Id)),
      throws(error(resource_error(look_inferences), cut_off(_, [Id|_])))]) :-
    add_rules_text("knowing_that(test_burn) :- numlist(1, 60000, L), sum_list(L, _), numlist(1, 60000, M), msort(M, _), between(1, 200000, _), fail.",
                   test, 0, [Id], none),
    limited(look, \+ kb_rules:knowing_that(test_burn), _).
test(the_same_goal_is_within_a_call, [cleanup(remove_rules(Id))]) :-
    add_rules_text("knowing_that(test_burn2) :- between(1, 600000, _), fail.", test, 0, [Id], none),
    limited(call, \+ kb_rules:knowing_that(test_burn2), Spent),
    Spent > 600000.
% What an added rule costs is charged to it, and not to the added rule that calls it.
test(an_added_rule_is_charged_what_it_costs,
     [cleanup((maplist(remove_rules, Ids), kb_vocabulary:forget_spent(t_account)))]) :-
    add_rules_text("knowing_that(test_outer_cost) :- knowing_that(test_inner_cost), between(1, 1000, _), fail.
                    knowing_that(test_outer_cost).
                    knowing_that(test_inner_cost) :- between(1, 50000, _), fail.
                    knowing_that(test_inner_cost).", test, 0, Ids, none),
    Ids = [Outer, _, Inner, _],
    limited(call, kb_rules:knowing_that(test_outer_cost), t_account, _),
    kb_vocabulary:rule_spent(t_account, Inner, I), I > 50000, I < 60000,
    kb_vocabulary:rule_spent(t_account, Outer, O), O > 1000, O < 10000,
    \+ kb_vocabulary:rule_spent(none, _, _).     % a call for nobody books nothing

:- end_tests(kb_sandbox).
