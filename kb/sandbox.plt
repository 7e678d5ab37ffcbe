:- begin_tests(kb_sandbox).
:- use_module(sandbox).
:- use_module(rulebase).
:- use_module(world).
:- use_module(models).

refused(Text) :-
    add_rules_text(Text, test, Ids, Error),
    Ids == [], Error = error(unsafe, _).

test(safe_body_is_accepted, [cleanup(remove_rules(Id))]) :-
    add_rules_text("knowing_that(test_arm(P)) :- holds(arm = P), position(P, _).", test, [Id], none).
test(shell_io_network_threads_halt_are_refused) :-
    forall(member(T, ["knowing_that(a) :- shell('rm -rf /').",
                      "knowing_that(a) :- open('/etc/passwd', read, _).",
                      "knowing_that(a) :- read_term(user_input, _, []).",
                      "knowing_that(a) :- tcp_connect(localhost:80, _, []).",
                      "knowing_that(a) :- thread_create(true, _, []).",
                      "knowing_that(a) :- halt.",
                      "knowing_that(a) :- G = halt, call(G)."]),
           refused(T)).
test(database_and_global_state_are_refused) :-
    forall(member(T, ["knowing_that(a) :- assertz(knowing_that(b)).",
                      "knowing_that(a) :- retract(recovery_rule(_, _, _)).",
                      "knowing_that(a) :- findall(x, retract(knowing_that(_)), _).",
                      "knowing_that(a) :- kb_world:forget_world(r1).",
                      "knowing_that(a) :- nb_setval(k, 1).",
                      "knowing_that(a) :- set_prolog_flag(stack_limit, 1).",
                      "knowing_that(a) :- op(700, xfx, ===>)."]),
           refused(T)).
test(looping_rule_is_cut_off, [cleanup(remove_rules(Id)), throws(error(resource_error(_), _))]) :-
    add_rules_text("knowing_that(test_loop) :- repeat, fail.", test, [Id], none),
    limited(kb_rules:knowing_that(test_loop)).
test(deep_recursion_is_cut_off, [cleanup(remove_rules(Id)), throws(error(resource_error(_), _))]) :-
    add_rules_text("knowing_that(test_deep(N)) :- M is N + 1, knowing_that(test_deep(M)).", test, [Id], none),
    limited(kb_rules:knowing_that(test_deep(0))).
test(query_reads_the_models, [setup(setup_run), cleanup(cleanup_run)]) :-
    run_query(r_sandbox, "holds(arm = A), in_model(expected, hand_opening = W)", 10, R),
    R.answers = [Answer],
    Answer.'A' == "park", Answer.'W' == "0.08",
    R.truncated == @(false).
test(query_answers_are_bounded, [setup(setup_run), cleanup(cleanup_run)]) :-
    run_query(r_sandbox, "between(1, 100, N)", 5, R),
    length(R.answers, 5),
    R.truncated == @(true).
test(query_must_be_safe, [setup(setup_run), cleanup(cleanup_run), throws(error(permission_error(call, sandboxed, _), _))]) :-
    run_query(r_sandbox, "shell(ls)", 5, _).

setup_run :-
    declare_world(r_sandbox, [frame(park, xyz(0.3, 0, 0.4))]),
    set_model(r_sandbox, current, [arm = park, clear_hand]),
    set_model(r_sandbox, expected, [arm = park, hand_opening = 0.08]).
cleanup_run :-
    forget_world(r_sandbox), forget_models(r_sandbox).

:- end_tests(kb_sandbox).
