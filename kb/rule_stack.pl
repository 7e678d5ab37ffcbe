:- module(kb_rule_stack,
          [ enter_rule/2,           % +RuleId, -Outer
            leave_rule/1,           % +Outer
            rule_stack/1,           % -RuleIds:list
            rules_seen_running/1,   % -RuleIds:list
            note_error_rules/1,     % +Formal
            error_rules/2,          % +Formal, -RuleIds:list
            forget_rule_stack/0
          ]).
:- use_module(library(lists), [append/3]).
:- use_module(library(apply), [maplist/3]).

/** <module> Which user rule is running (for the limits and the errors to name it)

While a clause added by a user runs, its rule id is on a stack
(enter_rule/2, leave_rule/1, both backtrackable; the stored clause calls
them through kb_rule_meter), so that a limit that cuts a call off can
name the rule that was running (rule_stack/1, rules_seen_running/1), and
an error one raises can name it too (note_error_rules/1, error_rules/2).
The stack lives in global variables of the thread the call runs in, made
anew as each call starts (forget_rule_stack/0).

    ?- forget_rule_stack, enter_rule(r1, _), rule_stack(S).
    S = [r1, r1].       % the stack, then the rule entered last
*/

%   rules_named(-N): the innermost N rules running are kept and named (in
%   the copy that survives an error, in a limit's error): the rule to blame
%   and the rules that called it, in a few words; the stack of a rule that
%   recurses a million deep is a million entries, copied at every step.
rules_named(8).

%   key_text_chars(-N): an error's text argument longer than this is keyed
%   by its length (error_key/2), not copied at every throw; shorter ones
%   still tell two errors apart.
key_text_chars(64).

% (These two are put in where they are used as the clauses are compiled:
% enter_rule/2 and leave_rule/1 run as every user rule starts and ends,
% where the meter counts every inference.)
goal_expansion(rules_named(N), N = V) :- rules_named(V).
goal_expansion(key_text_chars(N), N = V) :- key_text_chars(V).

%!  enter_rule(+RuleId, -Outer) is det.
%
%   The clause of RuleId starts: it goes on top of the rule stack (a
%   backtrackable global variable, so the stack is right after failure
%   and on backtracking into the clause). Outer is the stack before.
enter_rule(Id, Outer) :-
    (   nb_current(reprise_rule_stack, Outer) -> true ; Outer = [] ),
    b_setval(reprise_rule_stack, [Id|Outer]),
    (   Outer = [Id|_]                  % the same rule again, deeper: what names it stays
    ->  true
    ;   nb_setval(reprise_last_rule, Id),
        rules_named(N), innermost([Id|Outer], N, Top),
        nb_setval(reprise_rules_seen, Top)
    ).

%!  leave_rule(+Outer) is det.
%
%   The clause ended: the stack is Outer again.
leave_rule(Outer) :-
    b_setval(reprise_rule_stack, Outer),
    (   Outer = [Id|_], nb_current(reprise_rules_seen, [Id|_])
    ->  true                            % back in the same rule, less deep
    ;   rules_named(N), innermost(Outer, N, Top),
        nb_setval(reprise_rules_seen, Top)
    ).

%!  rule_stack(-RuleIds:list) is det.
%
%   The ids of the rules running now, innermost first, and last the rule
%   that was entered last (a limit may strike just after a rule's last
%   step failed, when the stack no longer holds it).
rule_stack(Ids) :-
    (   nb_current(reprise_rule_stack, Ids0), is_list(Ids0) -> true ; Ids0 = [] ),
    rules_named(N), innermost(Ids0, N, Top),    % a rule recursing a million deep is a million entries
    (   nb_current(reprise_last_rule, Last), atom(Last) -> append(Top, [Last], Ids) ; Ids = Top ).

innermost([], _, []) :- !.
innermost(_, 0, []) :- !.
innermost([Id|Ids], N, [Id|Top]) :- N1 is N - 1, innermost(Ids, N1, Top).

%!  rules_seen_running(-RuleIds:list) is det.
%
%   The innermost rules running as last seen entering or leaving, then the
%   rule entered last: a copy of the stack that backtracking and exceptions
%   do not unwind (for a stack overflow, named once the stacks are free).
rules_seen_running(Ids) :-
    (   nb_current(reprise_rules_seen, Seen), is_list(Seen) -> true ; Seen = [] ),
    (   nb_current(reprise_last_rule, Last), atom(Last) -> append(Seen, [Last], Ids) ; Ids = Seen ).

%!  note_error_rules(+Formal) is det.
%
%   An error(Formal, _) is being thrown: when rules are running, note which
%   (innermost first) and a small key of Formal, so that the error can name
%   them once the stack has unwound (error_rules/2). An error thrown with no
%   rule running notes nothing: it may be one rethrown on its way out.
note_error_rules(Formal) :-
    (   nb_current(reprise_rule_stack, Stack), Stack = [_|_]
    ->  rules_named(N), innermost(Stack, N, Top),
        error_key(Formal, Key),
        nb_setval(reprise_error_rules, thrown(Key, Top))
    ;   true
    ).

%!  error_rules(+Formal, -RuleIds:list) is semidet.
%
%   The rules running when error(Formal, _) was thrown, innermost first.
error_rules(Formal, Rules) :-
    nb_current(reprise_error_rules, thrown(Key, Rules)),
    error_key(Formal, Key).

% Formal's name and, for each argument, its name and arity (or the atomic
% value itself): enough to tell errors apart, small to copy.
error_key(Formal, Key) :-
    (   compound(Formal)
    ->  compound_name_arguments(Formal, Name, Args),
        maplist(argument_key, Args, Keys),
        compound_name_arguments(Key, Name, Keys)
    ;   Key = Formal
    ).

argument_key(A, K) :-
    (   var(A) -> K = '_'
    ;   ( atom(A) ; string(A) ), atom_length(A, L), key_text_chars(Max), L > Max -> K = text(L)   % not copied
    ;   atomic(A) -> K = A
    ;   functor(A, N, Ar), K = N/Ar
    ).

%!  forget_rule_stack is det.
%
%   A call starts: no rule has run, none raised an error.
forget_rule_stack :-
    b_setval(reprise_rule_stack, []),
    nb_setval(reprise_last_rule, none),
    nb_setval(reprise_rules_seen, []),
    nb_setval(reprise_error_rules, none).
