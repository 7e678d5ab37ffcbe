:- begin_tests(kb_session).
:- use_module(session).
:- use_module(run_state, [new_goals/3, end_run/1]).
:- use_module(library(lists), [member/2]).

% Where the program goes on after a plan, the rule saying nothing (default) or
% naming it: the knowledge base decides, by when the discrepancy was found.
resumes(Phase, Resume, Kind) :-
    new_goals(r_ses, suspended(program, 3, Phase, [], []), [object_held]),
    kb_session:resumption(r_ses, Resume, Kind).

test(a_step_interrupted_or_not_begun_is_done_again, [cleanup(end_run(r_ses)),
                                                     forall(member(Phase, [before, during]))]) :-
    resumes(Phase, default, Kind),
    Kind == retry.
test(a_step_that_had_finished_is_followed_by_the_next, [cleanup(end_run(r_ses))]) :-
    resumes(after, default, Kind),
    Kind == next.
test(the_rule_has_its_say, [cleanup(end_run(r_ses)),
                            forall(member(Resume-Kind0, [retry-retry, next-next, at(l)-goto]))]) :-
    resumes(after, Resume, Kind),
    Kind == Kind0.

:- end_tests(kb_session).
