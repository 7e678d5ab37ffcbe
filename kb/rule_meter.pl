:- module(kb_rule_meter,
          [ enter_user_rule/2,      % +RuleId, -Outer
            leave_user_rule/1,      % +Outer
            failed_user_rule/1,     % +Outer
            meter_rules/1,          % +Stack:list
            meter_off/0,
            user_rule/1,            % ?RuleId
            rule_spent/3,           % ?Account, ?RuleId, ?Inferences
            book_spent/1,           % +Account
            costliest_in_call/1,    % -RuleId
            forget_spent/1,         % +Account
            forget_meter/0
          ]).
:- use_module(library(lists), [member/2, max_member/2]).
:- use_module(library(pairs), [group_pairs_by_key/2]).
:- use_module(rule_stack, [enter_rule/2, leave_rule/1]).
:- use_module(rule_store, [rule_record/5]).

:- dynamic user_rule/1.             % RuleId: a clause a user added (kb_rulebase notes it)
:- thread_local call_spent/2.       % RuleId, the inferences spent in it in this call
:- dynamic rule_spent/3.            % Account, RuleId, the inferences spent in it (a run's)

/** <module> What each user rule costs (for a run's budget to name the rules that took it)

The meter charges the inferences of a call to the innermost added rule
running (call_spent/2, in the engine the call runs in); as the call ends
they are booked to the account it was made for, a run (rule_spent/3,
kept until forget_spent/1; an engine may serve other threads between
calls, so nothing is kept in it from one call to the next). The built-in
knowledge is not metered: it costs nothing to follow. The meter moves
when an added clause starts and ends (enter_user_rule/2,
leave_user_rule/1, which its stored body calls) and where sensor and
recovery rules are applied (meter_rules/1); a rule that fails leaves the
meter on it until the next of those, a few inferences of whoever comes
next at most.

    ?- forget_meter, enter_user_rule(r9, O), numlist(1, 1000, _),
       leave_user_rule(O), book_spent(run1), rule_spent(run1, r9, N).
    N = 2208.       % numlist/3's inferences, and the meter's own
*/

%!  enter_user_rule(+RuleId, -Outer) is det.
enter_user_rule(Id, Outer) :-
    enter_rule(Id, Outer),
    meter_to(Id).

%!  leave_user_rule(+Outer) is det.
leave_user_rule(Outer) :-
    leave_rule(Outer),
    (   Outer = [Id|_], nb_current(reprise_meter, meter(Id, _))
    ->  true                            % back in the rule being metered
    ;   meter_rules(Outer)
    ).

%!  failed_user_rule(+Outer) is failure.
%
%   The clause has no more answers: the meter goes back to the rule it was
%   called from, and the clause fails.
failed_user_rule(Outer) :-
    meter_rules(Outer),
    fail.

%!  meter_rules(+Stack:list) is det.
%
%   From now on the inferences go to the innermost added rule of Stack (rule
%   ids, innermost first), or to none.
meter_rules(Stack) :-
    (   member(Id, Stack), user_rule(Id) -> meter_to(Id) ; meter_to(none) ), !.

%!  forget_meter is det.
%
%   A call starts: nothing is metered, no rule has cost it anything.
forget_meter :-
    nb_setval(reprise_meter, meter(none, 0)),
    retractall(call_spent(_, _)).

%!  meter_off is det.
%
%   What has run is charged; nothing more is metered (the call ends).
meter_off :-
    meter_to(none).

meter_to(To) :-
    (   nb_current(reprise_meter, meter(At, Since))
    ->  (   At == To
        ->  true
        ;   statistics(inferences, Now),
            charge(At, Now - Since),
            nb_setval(reprise_meter, meter(To, Now))
        )
    ;   statistics(inferences, Now),
        nb_setval(reprise_meter, meter(To, Now))
    ).

charge(none, _) :- !.
charge(Id, N) :-
    (   retract(call_spent(Id, N0)) -> N1 is N0 + N ; N1 is N ),
    assertz(call_spent(Id, N1)).

%!  book_spent(+Account) is det.
%
%   The call ends: what its rules cost goes to Account (`none`: to nobody).
book_spent(Account) :-
    (   call_spent(_, _)
    ->  forall(retract(call_spent(Id, N)),
               (   Account == none
               ->  true
               ;   (   retract(rule_spent(Account, Id, N0)) -> N1 is N0 + N ; N1 = N ),
                   assertz(rule_spent(Account, Id, N1))
               ))
    ;   true
    ).

%!  costliest_in_call(-RuleId) is semidet.
%
%   RuleId is the costliest clause, in this call so far, of the added text
%   that has cost it the most (its clauses together); fails when no added
%   rule has cost anything.
costliest_in_call(Id) :-
    findall(Origin-(N-I),
            ( call_spent(I, N), N > 0, rule_record(I, _, _, Origin, _) ),
            Pairs),
    Pairs \== [],
    msort(Pairs, Sorted),
    group_pairs_by_key(Sorted, ByText),
    findall(Sum-Top,
            ( member(_-Costs, ByText), sum_costs(Costs, 0, Sum),
              max_member(_-Top, Costs) ),
            Totals),
    max_member(_-Id, Totals).

sum_costs([], S, S).
sum_costs([N-_|T], S0, S) :- S1 is S0 + N, sum_costs(T, S1, S).

%!  forget_spent(+Account) is det.
%
%   A run starts (or ends): no rule has cost it anything.
forget_spent(Account) :-
    retractall(rule_spent(Account, _, _)).

