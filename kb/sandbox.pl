:- module(kb_sandbox,
          [ safe_clause/1,          % +Clause
            limited/1,              % :Goal
            run_query/4             % +Run, +Text, +MaxAnswers, -Result:dict
          ]).
:- use_module(library(sandbox), [safe_goal/1]).
:- use_module(library(time), [call_with_time_limit/2]).
:- use_module(library(solution_sequences), [limit/2]).
:- use_module(library(lists), [member/2, append/3]).
:- use_module(library(apply), [maplist/3, exclude/3]).
:- use_module(library(yall), [(>>)/3, (>>)/4]).
:- use_module(library(error), [domain_error/2, existence_error/2, permission_error/3]).
:- use_module(library(occurs), [sub_term/2]).
:- use_module(settings, [kb_setting/2]).
:- use_module(world, [vocabulary/1, with_model/3, holds/1, current_run/1]).
:- use_module(models, [model/3, fact_text/2]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(rules, []).

:- meta_predicate limited(0).

/** <module> Rules and queries from users are untrusted code

A clause a user adds may have a body: it must be a safe goal in the sense
of SWI-Prolog's library(sandbox) (no I/O, no changes to the database, no
calls to anything not known to be harmless), where the knowledge base's
own vocabulary (kb_world:vocabulary/1) and the "knowing that" knowledge
(whose clauses were all checked when added) count as safe.

Whatever it calls, every call into the knowledge base from the monitor or
a query runs under limited/1: at most max_inferences_per_call inferences
and max_seconds_per_call seconds, so a rule that loops or recurses without
end is cut off with an error, never hangs a run or the server.

    ?- safe_clause((knowing_that(x(P)) :- holds(arm = P))).
    true.
    ?- catch(safe_clause((knowing_that(x) :- retract(knowing_that(_)))), E, true).
    E = error(permission_error(call, sandboxed, retract(knowing_that(_))), _).
*/

:- multifile sandbox:safe_primitive/1.
% Every clause of knowing_that/1 was checked when it was added.
sandbox:safe_primitive(kb_rules:knowing_that(_)).

%!  safe_clause(+Clause) is det.
%
%   Clause's body may be called by the reasoning: it must not name a
%   module (`M:G` reaches past kb_rules), must not change the database or
%   global state (even kb_rules' own clauses: a rule may not remove
%   another), and must be a safe goal for library(sandbox).
%
%   @error permission_error(call, sandboxed, Goal) naming the first
%   unsafe goal of Clause's body.
safe_clause((_ :- Body)) :- !,
    (   sub_term(Sub, Body), compound(Sub), Sub = _:_
    ->  permission_error(call, sandboxed, Sub)
    ;   sub_term(Sub, Body), callable(Sub), functor(Sub, Name, Arity),
        changes_state(Name, Arity)
    ->  permission_error(call, sandboxed, Sub)
    ;   safe_goal(kb_rules:Body)
    ).
safe_clause(_).

% What changes the database, flags, operators or global variables.
changes_state(Name, _) :-
    memberchk(Name, [assert, asserta, assertz, retract, retractall, abolish, erase,
                     recorda, recordz, flag, nb_setval, b_setval, nb_linkval,
                     set_prolog_flag, create_prolog_flag, op, dynamic, compile_predicates,
                     set_stream, set_flag, setting, set_setting, nb_setarg, nb_linkarg]).

%!  limited(:Goal) is semidet.
%
%   Calls Goal (once) within the inference and time limits.
%
%   @error resource_error(inferences) or resource_error(time) when Goal
%   goes past a limit.
limited(Goal) :-
    kb_setting(max_inferences_per_call, Inferences),
    kb_setting(max_seconds_per_call, Seconds),
    catch(call_with_time_limit(Seconds,
                               call_with_inference_limit(Goal, Inferences, Result)),
          time_limit_exceeded,
          throw(error(resource_error(time), context(limited/1, Seconds)))),
    (   Result == inference_limit_exceeded
    ->  throw(error(resource_error(inferences), context(limited/1, Inferences)))
    ;   true
    ).

%!  run_query(+Run, +Text, +MaxAnswers, -Result:dict) is det.
%
%   Answers the query Text against Run: holds/1 reads its CurrentModel,
%   in_model(Which, Fact) any of its three models, and the whole
%   vocabulary and "knowing that" knowledge is there. Read-only: the goal
%   must be safe (library(sandbox)). Result has `answers`, a list of dicts
%   from variable name to value (text), at most MaxAnswers of them, and
%   `truncated`.
run_query(Run, Text, Max, _{answers: Answers, truncated: Truncated}) :-
    term_string(Goal, Text, [variable_names(VNs), module(kb_ops), syntax_errors(error)]),
    (   var(Goal) -> domain_error(query, Text) ; true ),
    safe_goal(kb_sandbox:Goal),
    (   model(Run, current, Current) -> true ; existence_error(run, Run) ),
    exclude([N=_]>>sub_atom(N, 0, 1, _, '_'), VNs, Named),
    Max1 is Max + 1,
    findall(Named, limit(Max1, with_model(Run, Current, Goal)), All0),
    length(All0, N0),
    (   N0 > Max -> Truncated = @(true), length(All, Max), append(All, _, All0)
    ;   Truncated = @(false), All = All0
    ),
    maplist(answer_dict, All, Answers).

answer_dict(Bindings, Dict) :-
    maplist([N=V, N-T]>>fact_text(V, T), Bindings, Pairs),
    dict_pairs(Dict, _, Pairs).

%!  in_model(+Which, ?Fact) is nondet.
%
%   For queries: Fact is in the run's initial, expected or current model.
in_model(Which, Fact) :-
    current_run(Run),
    model(Run, Which, Facts),
    member(Fact, Facts).

% The query's goal may call the vocabulary and knowing_that directly.
:- use_module(world, [frame/1, position/2, normal_place/2, dist/3, value/2,
                      feeder_pitch/1, feeder_slot/1, feeder_part_size/1,
                      part_expected_at/1, part_near/2, part_seen_at/1,
                      approach_point/2, lift_point/2]).
knowing_that(F) :- kb_rules:knowing_that(F).
