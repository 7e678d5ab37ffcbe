:- module(kb_sandbox,
          [ checked_body/2,         % +Body, -Compiled
            read_user_term/4,       % +Stream, -Term, -VarNames, -Span
            limited/1,              % :Goal
            limited/3,              % +Budget, :Goal, -Spent
            limited/4,              % +Budget, :Goal, +Account, -Spent
            run_query/4             % +Run, +Text, +MaxAnswers, -Result:dict
          ]).
:- use_module(library(sandbox), [safe_goal/1]).
:- use_module(library(time), [alarm/4, remove_alarm/1]).
:- use_module(library(solution_sequences), [limit/2]).
:- use_module(library(lists), [reverse/2]).
:- use_module(library(occurs), [sub_term/2]).
:- use_module(library(apply), [maplist/3, exclude/3, foldl/4]).
:- use_module(library(yall), [(>>)/3, (>>)/4, (>>)/5]).
:- use_module(library(error), [domain_error/2, existence_error/2]).
:- use_module(settings, [kb_setting/2]).
:- use_module(vocabulary, [compile_body/2, forget_rules/0]).
:- use_module(rule_stack, [rule_stack/1, rules_seen_running/1, note_error_rules/1,
                           error_rules/2]).
:- use_module(rule_meter, [meter_off/0, book_spent/1, costliest_in_call/1]).
:- use_module(world, [with_model/3]).
:- use_module(models, [model/3, fact_text/2]).
:- use_module(ops, [op(_, _, _)]).

:- meta_predicate limited(0), limited(+, 0, -), limited(+, 0, +, -).
:- multifile sandbox:safe_primitive/1,
             prolog:prolog_exception_hook/5.
:- dynamic prolog:prolog_exception_hook/5.
:- thread_local limits_set/0.

/** <module> Rules and queries from users are untrusted code

Two walls stand between a user's text and the machine:

  1. The allow-list (kb_vocabulary): a clause body or a query may call
     only the rule vocabulary. checked_body/2 compiles it, replacing
     each word by its implementation, so what is stored calls exactly
     the vocabulary's predicates, module and all.
  2. library(sandbox) then checks the compiled body once more, so that a
     mistake in the vocabulary table cannot open a way to I/O or the
     database.

And every call into the knowledge base from the monitor or a query runs
under limited/1: at most max_inferences_per_call inferences (and
max_inferences_per_rule more for each rule in the knowledge base) and
max_seconds_per_call seconds, its own stacks at most
max_stack_bytes_per_call, integers at most max_integer_bytes. The
vocabulary has no way to catch the exceptions that cut a call off
(catch/3 and the *cleanup* predicates are not in it), and every word does
a bounded amount of work in one step, so the limits are checked at the
next inference whatever the goal does. When a limit cuts a call off, the
error names the user rules that were running, innermost first (see
kb_rule_stack:enter_rule/2).

    ?- checked_body((holds(arm = P), position(P, _)), B).
    B = (kb_world:holds(arm=P), kb_world:position(P, _)).
    ?- catch(checked_body(shell(ls), _), E, true).
    E = error(permission_error(call, vocabulary, shell(ls)), _).
*/

%!  checked_body(+Body, -Compiled) is det.
%
%   Compiled is the body a user's Body runs as.
%
%   @error permission_error(call, vocabulary, Goal) naming the first
%   goal outside the rule vocabulary; instantiation_error in context
%   vocabulary(_) for a goal that is a variable.
checked_body(Body, Compiled) :-
    compile_body(Body, Compiled),
    safe_goal(Compiled).

% library(sandbox) cannot see into dynamic predicates and global
% variables: the vocabulary's model and world words are declared safe, as
% what they are (they read the model being reasoned about, the run's world
% and the settings). kb_sandbox.plt checks that every word passes.
sandbox:safe_primitive(kb_rules:knowing_that(_)).
sandbox:safe_primitive(kb_models:in_model(_, _)).
sandbox:safe_primitive(kb_world:holds(_)).
sandbox:safe_primitive(kb_world:frame(_)).
sandbox:safe_primitive(kb_world:position(_, _)).
sandbox:safe_primitive(kb_world:normal_place(_, _)).
sandbox:safe_primitive(kb_world:dist(_, _, _)).
sandbox:safe_primitive(kb_world:value(_, _)).
sandbox:safe_primitive(kb_world:feeder_pitch(_)).
sandbox:safe_primitive(kb_world:feeder_slot(_)).
sandbox:safe_primitive(kb_world:feeder_part_size(_)).
sandbox:safe_primitive(kb_world:part_size(_, _)).
sandbox:safe_primitive(kb_world:part_expected_at(_)).
sandbox:safe_primitive(kb_world:part_near(_, _)).
sandbox:safe_primitive(kb_world:part_seen_at(_)).
sandbox:safe_primitive(kb_world:approach_point(_, _)).
sandbox:safe_primitive(kb_world:lift_point(_, _)).

%!  read_user_term(+Stream, -Term, -VarNames, -Span) is det.
%
%   Reads the next term of a user's text with the knowledge base's
%   operators and nothing else, and no quasi-quotations (their parsers
%   would run while reading). Span is `end` at the end of the text, else
%   Start-End, the character positions of the term in the text.
%
%   @error syntax_error with the stream position.
read_user_term(In, Term, VNs, Span) :-
    read_term(In, Term, [variable_names(VNs), syntax_errors(error), module(kb_ops),
                         quasi_quotations(QQ), term_position(At)]),
    no_quasi_quotations(QQ),
    (   Term == end_of_file
    ->  Span = end
    ;   stream_position_data(line_count, At, Line),
        no_nul(Term, Line),
        stream_position_data(char_count, At, Start),
        stream_property(In, position(After)),
        stream_position_data(char_count, After, End),
        Span = Start-End
    ).

% A query is one term; the full stop may be left out.
read_query(Text, Goal, VNs) :-
    term_string(Goal, Text, [variable_names(VNs), syntax_errors(error), module(kb_ops),
                             quasi_quotations(QQ)]),
    no_quasi_quotations(QQ),
    no_nul(Goal, 1),
    (   var(Goal) -> throw(error(instantiation_error, vocabulary(Goal))) ; true ).

% A quoted text may write NUL as an escape ('a\\x0\\b'): no text outside
% Prolog can hold it, so it is refused as the character itself is.
no_nul(Term, Line) :-
    (   sub_term(S, Term), ( atom(S) ; string(S) ),
        atom_codes(S, Codes), memberchk(0, Codes)
    ->  throw(error(domain_error(representable_code, 0), line(Line)))
    ;   true
    ).

no_quasi_quotations(QQ) :-
    (   QQ == [] -> true ; domain_error(text_without_quasi_quotations, QQ) ).

%!  limited(:Goal) is semidet.
%
%   limited(call, Goal, _): Goal once, within the limits of a call.
limited(Goal) :-
    limited(call, Goal, _).

%!  limited(+Budget, :Goal, -Spent) is semidet.
%
%   Calls Goal once, within Budget: `call` (max_inferences_per_call and
%   max_inferences_per_rule for each clause in the knowledge base,
%   max_seconds_per_call), `look`, one look at the sensors
%   (max_inferences_per_look and max_seconds_per_look, and
%   max_inferences_per_look_rule and max_seconds_per_look_rule for each
%   sensor rule in force), `apply`, a rule change the service
%   has checked, applied by a worker (rule_change_calls calls' inferences,
%   max_seconds_per_rule_change), or check(N), following a program of N
%   instructions before it runs (a look's inferences and
%   max_inferences_per_check_step for each, max_seconds_per_call); Spent
%   the inferences it took.
%
%   @error resource_error(inferences), resource_error(time) or
%   resource_error(stack) in context cut_off(Limit, RuleIds) when Goal goes
%   past a limit of a call (look_inferences, look_time for a look's);
%   RuleIds the rules that were running, innermost first, then the rule
%   entered last ([] when none ran).
%   @error any other error(Formal, Context) that a rule raised, as
%   error(Formal, in_rules(RuleIds, Context)): the rules running where it
%   was thrown, innermost first.
limited(Budget, Goal, Spent) :-
    limited(Budget, Goal, none, Spent).

%!  limited(+Budget, :Goal, +Account, -Spent) is semidet.
%
%   As limited/3, what the added rules cost booked to Account (a run's id;
%   `none`: to nobody), kb_rule_meter:rule_spent/3, whether Goal succeeds,
%   fails or is cut off.
limited(Budget, Goal, Account, Spent) :-
    setup_call_cleanup(true, limited_(Budget, Goal, Spent), book_spent(Account)).

limited_(Budget, Goal, Spent) :-
    budget(Budget, Inferences, Seconds),
    thread_limits,
    b_setval(reprise_limited, true),
    forget_rules,
    nb_setval(reprise_rules_applied, 0),
    statistics(inferences, I0),
    catch(catch(setup_call_cleanup(
                    alarm(Seconds, time_up, Alarm, [remove(false)]),
                    catch(call_with_inference_limit(once(Goal), Inferences, Result),
                          error(resource_error(What), Context),
                          stack_cut_off(What, Context)),
                    remove_alarm(Alarm)),
                cut_off(Kind, Rules),
                cut_off(Budget, Kind, Rules, Seconds, Inferences)),
          error(Formal, Context),
          ( meter_off, in_rules(Formal, Context) )),
    (   Result == inference_limit_exceeded
    ->  cut_off(Budget, inferences, [], Seconds, Inferences)
    ;   true
    ),
    meter_off,
    statistics(inferences, I1),
    Spent is I1 - I0.

budget(call, Inferences, Seconds) :-
    inference_limit(max_inferences_per_call, max_inferences_per_rule, Inferences),
    kb_setting(max_seconds_per_call, Seconds).
budget(look, Inferences, Seconds) :-
    look_inferences(Inferences),
    kb_setting(max_seconds_per_look, Base),
    kb_setting(max_seconds_per_look_rule, PerRule),
    kb_sensing:sensor_rule_count(Rules),
    Seconds is Base + PerRule * Rules.
budget(apply, Inferences, Seconds) :-
    inference_limit(max_inferences_per_call, max_inferences_per_rule, Call),
    kb_setting(rule_change_calls, Calls),
    Inferences is Calls * Call,
    kb_setting(max_seconds_per_rule_change, Seconds).
budget(check(Steps), Inferences, Seconds) :-
    integer(Steps), Steps >= 0,
    look_inferences(Look),
    kb_setting(max_inferences_per_check_step, PerStep),
    Inferences is Look + PerStep * Steps,
    kb_setting(max_seconds_per_call, Seconds).

% max_inferences_per_look, and max_inferences_per_look_rule for each sensor rule.
look_inferences(Inferences) :-
    kb_setting(max_inferences_per_look, Base),
    kb_setting(max_inferences_per_look_rule, PerRule),
    kb_sensing:sensor_rule_count(Rules),
    Inferences is Base + PerRule * Rules.

% The Base setting, and the PerRule setting for each clause there is.
inference_limit(BaseSetting, PerRuleSetting, Inferences) :-
    kb_setting(BaseSetting, Base),
    kb_setting(PerRuleSetting, PerRule),
    (   current_predicate(kb_rulebase:rule_count/1)
    ->  kb_rulebase:rule_count(Rules)
    ;   Rules = 0
    ),
    Inferences is Base + PerRule * Rules.

% The stacks overflowed: the rules running where they did are named (the
% stack of rules has unwound by now; kb_rule_stack keeps a copy that does
% not unwind).
stack_cut_off(Stack, _) :-
    memberchk(Stack, [stack, global_stack, local_stack, trail_stack]), !,
    kb_setting(max_stack_bytes_per_call, Bytes),
    rules_seen_running(Rules),
    throw(error(resource_error(stack), cut_off(Bytes, Rules))).
stack_cut_off(Other, Context) :-
    throw(error(resource_error(Other), Context)).

% An error a rule raised names the rules (a limit names them already).
in_rules(Formal, Context) :-
    (   Formal \= resource_error(_),
        error_rules(Formal, Rules)
    ->  throw(error(Formal, in_rules(Rules, Context)))
    ;   throw(error(Formal, Context))
    ).

% What was spent is charged, then the call is cut off: resource_error(time) or
% (inferences) of a call, (look_time) or (look_inferences) of a look.
cut_off(Budget, Kind, Rules0, Seconds, Inferences) :-
    meter_off,
    % the added rule that cost this call the most is the one to blame (many cheap rules
    % together: the text with the most of them), else the rule that was running
    (   costliest_in_call(Id) -> Rules = [Id|Rules0] ; Rules = Rules0 ),
    (   Kind == time -> Limit = Seconds ; Limit = Inferences ),
    (   Budget == call -> Resource = Kind
    ;   functor(Budget, Name, _), atomic_list_concat([Name, Kind], '_', Resource)
    ),
    throw(error(resource_error(Resource), cut_off(Limit, Rules))).

% The alarm's handler runs in the thread it interrupts, where the rule
% stack is as it was at that moment.
time_up :-
    rule_stack(Rules),
    throw(cut_off(time, Rules)).

% The inference limit is an exception raised where the goal is; before it
% unwinds the stack, note which user rules were running.
% Any other error: note the rules running where it is thrown (the hook
% only looks; it fails, so the error goes on as it was).
prolog:prolog_exception_hook(error(Formal, _), _, _, _, _) :-
    nb_current(reprise_limited, true),
    Formal \= resource_error(_),
    note_error_rules(Formal),
    fail.
prolog:prolog_exception_hook(inference_limit_exceeded, cut_off(inferences, Rules), _, _, _) :-
    nb_current(reprise_limited, true),
    rule_stack(Rules).

% Stack and integer limits are per thread: set them once in each.
thread_limits :-
    limits_set, !.
thread_limits :-
    kb_setting(max_stack_bytes_per_call, Stack),
    kb_setting(max_integer_bytes, Integer),
    set_prolog_flag(stack_limit, Stack),
    set_prolog_flag(max_integer_size, Integer),
    assertz(limits_set).

%!  run_query(+Run, +Text, +MaxAnswers, -Result:dict) is det.
%
%   Answers the query Text against Run: holds/1 reads its CurrentModel,
%   in_model(Which, Fact) any of its three models, and the rest of the
%   rule vocabulary is there; nothing else (the goal is compiled like a
%   rule's body). Result has `answers`, a list of dicts from variable
%   name to value (text), at most MaxAnswers of them and at most
%   max_query_answer_bytes characters in all, and `truncated`.
run_query(Run, Text, Max, _{answers: Answers, truncated: Truncated}) :-
    read_query(Text, Goal, VNs),
    checked_body(Goal, Compiled),
    (   model(Run, current, Current) -> true ; existence_error(run, Run) ),
    exclude([N=_]>>sub_atom(N, 0, 1, _, '_'), VNs, Named),
    Max1 is Max + 1,
    findall(Pairs,
            limit(Max1, ( with_model(Run, Current, Compiled),
                          maplist([N=V, N-T]>>fact_text(V, T), Named, Pairs) )),
            All),
    kb_setting(max_query_answer_bytes, Bytes),
    foldl(within_budget(Max), All, state(0, Bytes, []), state(_, _, Kept0)),
    reverse(Kept0, Kept),
    length(All, NAll), length(Kept, NKept),
    (   NKept < NAll -> Truncated = @(true) ; Truncated = @(false) ),
    maplist([Ps, D]>>dict_pairs(D, _, Ps), Kept, Answers).

% Keep answers while there is room: at most Max, within the byte budget.
within_budget(Max, Pairs, state(N, Left, Kept), State) :-
    (   N < Max,
        foldl([_-T, S0, S]>>(string_length(T, L), S is S0 + L), Pairs, 0, Size),
        Size =< Left
    ->  N1 is N + 1, Left1 is Left - Size,
        State = state(N1, Left1, [Pairs|Kept])
    ;   State = state(Max, 0, Kept)
    ).
