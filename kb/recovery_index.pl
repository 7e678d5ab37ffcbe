:- module(kb_recovery_index,
          [ recovery_rule_in_order/4,% -Name, -Rule, -VarNames, -Id
            recovery_rule_for/5,    % +Goals, -Name, -Rule, -VarNames, -Id
            index_recovery_rule/1,  % +Id
            forget_recovery_rule/1  % +Id
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(lists), [member/2]).
:- use_module(rules, []).
:- use_module(rule_store, [rule_record/5, rule_clause/2]).
:- use_module(models, [fact_attribute/2]).

:- dynamic recovery_rank/2,          % Id, its place in the order recovery tries rules in
           recovery_goal/2.          % Key (goal_key/2), Id: a rule with a goal like that

/** <module> The recovery rules in the order recovery tries them

Recovery (kb_recovery) looks for the first rule with a goal like one of
those it must obtain. The rules are indexed as they come (kb_rulebase
calls index_recovery_rule/1 for each clause it adds, in the transaction
that adds it, and forget_recovery_rule/1 for each it removes): each by
its rank, and by what each of its goals is about (an attribute, or
not(Attribute)), so that recovery_rule_for/5 goes through the rules that
may apply rather than through every rule.

    ?- once(recovery_rule_for([object_held], Name, _, _, _)).
    Name = regrasp_displaced.      % the first rule with a goal about object_held
*/

%!  recovery_rule_in_order(-Name, -Rule, -VarNames, -Id) is nondet.
%
%   The recovery rules in the order recovery tries them: rules users
%   added first, oldest first (so that a rule added for a situation the
%   built-in rules also cover is the one used), then the built-in rules
%   in the order of default_rules.pl.
recovery_rule_in_order(Name, Rule, VNs, Id) :-
    (   rule_record(Id, recovery_rule, _, Origin, _), Origin \== builtin
    ;   rule_record(Id, recovery_rule, _, builtin, _)
    ),
    rule_clause(Id, Ref),
    clause(kb_rules:recovery_rule(Name, Rule, VNs), true, Ref).

%!  recovery_rule_for(+Goals:list, -Name, -Rule, -VNs, -Id) is nondet.
%
%   As recovery_rule_in_order/4, the rules that have a goal like one of
%   Goals (by goal_key/2), found through the index rather than by going
%   through every rule.
recovery_rule_for(Goals, Name, Rule, VNs, Id) :-
    (   member(G, Goals), goal_key(G, '$any')     % a goal about anything: every rule
    ->  findall(Rank-Id0, recovery_rank(Id0, Rank), Ranked0)
    ;   findall(Rank-Id0,
                ( member(G, Goals), goal_key(G, K),
                  ( recovery_goal(K, Id0) ; recovery_goal('$any', Id0) ),
                  recovery_rank(Id0, Rank) ),
                Ranked0)
    ),
    sort(Ranked0, Ranked),
    member(_-Id, Ranked),
    rule_clause(Id, Ref),
    clause(kb_rules:recovery_rule(Name, Rule, VNs), true, Ref).

% What a goal is about: its attribute, or not(Attribute); '$any' for a
% goal that is a variable (it is about anything).
goal_key(G, '$any') :- var(G), !.
goal_key(not F, K) :- !,
    (   nonvar(F), fact_attribute(F, A), atom(A) -> K = not(A) ; K = '$any' ).
goal_key(F, K) :-
    (   fact_attribute(F, A), atom(A) -> K = A ; K = '$any' ).

%!  forget_recovery_rule(+Id) is det.
%
%   The clause Id is gone: it is no longer in the index.
forget_recovery_rule(Id) :-
    retractall(recovery_rank(Id, _)),
    retractall(recovery_goal(_, Id)).

%!  index_recovery_rule(+Id) is det.
%
%   The clause Id, when it is a recovery rule, goes into the index. Its
%   rank: the added ones first, oldest first (ids count up as clauses
%   come), then the built-in ones in the order of default_rules.pl.
index_recovery_rule(Id) :-
    (   rule_record(Id, recovery_rule, _, Origin, _),
        rule_clause(Id, Ref),
        clause(kb_rules:recovery_rule(_, to_obtain Gs when _ do _, _), true, Ref)
    ->  atom_concat(r, N0, Id), atom_number(N0, N),
        (   Origin == builtin -> Rank = 1-N ; Rank = 0-N ),
        assertz(recovery_rank(Id, Rank)),
        forall(( member(G, Gs), goal_key(G, K) ), assertz(recovery_goal(K, Id)))
    ;   true                                % not a recovery rule
    ).
